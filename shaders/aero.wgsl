// The aerodynamic buildup: the twin of src/model/aero.rs (AeroModel::eval) in f32. On the GPU the
// static and control terms are summed directly (each trajectory has its own controls), which
// the CPU folds into one table; the two are equal (tested on the CPU, and here via verify).

struct Config {
    rudder: f32,
    aileron_left: f32,
    aileron_right: f32,
    elevator: f32,
    method: u32,
    flags: u32,
    b: f32,
    cbar: f32,
    cg: vec3<f32>,
    // Effects: factors on the aileron, rudder and elevator increments, on the forced-
    // oscillation and on the rotary increments; static asymmetry (c0, c1, c2) of CY, Cl, Cn.
    k_aileron: f32,
    k_rudder: f32,
    k_elevator: f32,
    k_osc: f32,
    k_rotary: f32,
    asym_cy: vec3<f32>,
    asym_cl: vec3<f32>,
    asym_cn: vec3<f32>,
    // The control tables' deflection cells: the controls are fixed for a run, so they are
    // located once when the run is loaded, not in every evaluation (the CPU folds them).
    elevator_cell: Cell,
    aileron_right_cell: Cell,
    aileron_left_cell: Cell,
    // At -|rudder|: positive rudder reads the table mirrored.
    rudder_cell: Cell,
}

struct AeroOut {
    c: C6,
    omega_hat: f32,
    osc_hat: vec3<f32>,
    kcase: u32,
}

fn load_config(i: u32) -> Config {
    let none = Cell(0u, 0.0);
    let cfg = Config(
        0.0,
        0.0,
        0.0,
        0.0,
        u32(param(P_METHOD, i)),
        u32(param(P_FLAGS, i)),
        param(P_B, i),
        param(P_CBAR, i),
        vec3<f32>(param(P_CG_X, i), param(P_CG_Y, i), param(P_CG_Z, i)),
        param(P_K_AILERON, i),
        param(P_K_RUDDER, i),
        param(P_K_ELEVATOR, i),
        param(P_K_OSC, i),
        param(P_K_ROTARY, i),
        vec3<f32>(param(P_ASYM, i), param(P_ASYM + 1u, i), param(P_ASYM + 2u, i)),
        vec3<f32>(param(P_ASYM + 3u, i), param(P_ASYM + 4u, i), param(P_ASYM + 5u, i)),
        vec3<f32>(param(P_ASYM + 6u, i), param(P_ASYM + 7u, i), param(P_ASYM + 8u, i)),
        none,
        none,
        none,
        none,
    );
    let c = vec4<f32>(param(P_RUDDER, i), param(P_AILERON_LEFT, i), param(P_AILERON_RIGHT, i),
        param(P_ELEVATOR, i));
    return with_controls(cfg, c);
}

// `cfg` with the controls c (rudder, left and right aileron, elevator; deg), their tables'
// deflection cells located: once per run, and once per step while a schedule moves them.
fn with_controls(cfg_in: Config, c: vec4<f32>) -> Config {
    var cfg = cfg_in;
    let clamp_on = (cfg.flags & F_CLAMP) != 0u;
    cfg.rudder = c.x;
    cfg.aileron_left = c.y;
    cfg.aileron_right = c.z;
    cfg.elevator = c.w;
    let deflection = descs[T_AILERON].a2;
    cfg.elevator_cell = locate(descs[T_ELEVATOR].a2, c.w, clamp_on);
    cfg.aileron_right_cell = locate(deflection, c.z, clamp_on);
    cfg.aileron_left_cell = locate(deflection, c.y, clamp_on);
    cfg.rudder_cell = locate(descs[T_RUDDER].a2, -abs(c.x), clamp_on);
    return cfg;
}

// C_static + dC_de + dC_aR + S dC_aR(-beta) + dC_dr (mirrored for positive rudder). The
// control tables share the static table's alpha/beta grid (checked when packing).
fn static_and_controls(cfg: Config, ca: Cell, cb: Cell, cnb: Cell) -> C6 {
    let ts = descs[T_STATIC];
    let te = descs[T_ELEVATOR];
    let tai = descs[T_AILERON];
    let tr = descs[T_RUDDER];
    var acc = lookup2(ts, ca, cb);
    acc = c6_axpy(acc, cfg.k_elevator, lookup3(te, ca, cb, cfg.elevator_cell));
    acc = c6_axpy(acc, cfg.k_aileron, lookup3(tai, ca, cb, cfg.aileron_right_cell));
    acc = c6_axpy(acc, cfg.k_aileron, c6_mirror(lookup3(tai, ca, cnb, cfg.aileron_left_cell)));
    if (cfg.rudder <= 0.0) {
        acc = c6_axpy(acc, cfg.k_rudder, lookup3(tr, ca, cb, cfg.rudder_cell));
    } else {
        acc = c6_axpy(acc, cfg.k_rudder, c6_mirror(lookup3(tr, ca, cnb, cfg.rudder_cell)));
    }
    return acc;
}

// One forced-oscillation term at its alpha cell ca: at the oscillatory rate, or with the new
// lookup at the full rate minus at its steady part (full - oscillatory).
fn osc_term(t: Table, ca: Cell, full: f32, osc: f32, new_lookup: bool, clamp_on: bool) -> C6 {
    if (new_lookup) {
        let hi = lookup2(t, ca, locate(t.a1, full, clamp_on));
        let lo = lookup2(t, ca, locate(t.a1, full - osc, clamp_on));
        return c6_axpy(hi, -1.0, lo);
    }
    return lookup2(t, ca, locate(t.a1, osc, clamp_on));
}

// The nondimensional rates the tables are read at: the blending's steady Omega b/2V and its
// oscillatory rest (p b/2V, q cbar/2V, r b/2V), and the full body rates so scaled.
struct RateHats {
    omega: f32,
    osc: vec3<f32>,
    full: vec3<f32>,
    kcase: u32,
}

fn rate_hats(cfg: Config, alpha: f32, ca_: f32, sa_: f32, cb_: f32, sb_: f32, w: vec3<f32>, v: f32) -> RateHats {
    let s = split_rates(cfg.method, w, alpha, ca_, sa_, cb_, sb_);
    let vv = max(v, MIN_AIRSPEED_FPS);
    let k = vec3<f32>(cfg.b, cfg.cbar, cfg.b) / (2.0 * vv);
    return RateHats(s.omega * k.x, s.osc * k, w * k, s.kcase);
}

// The model at angles (deg) with direction cosines, body rates w (rad/s) and airspeed v.
fn aero_eval(cfg: Config, alpha: f32, beta: f32, ca_: f32, sa_: f32, cb_: f32, sb_: f32, w: vec3<f32>, v: f32) -> AeroOut {
    let clamp_on = (cfg.flags & F_CLAMP) != 0u;
    let new_lookup = (cfg.flags & F_NEW_LOOKUP) != 0u;
    let zero = (cfg.flags & F_OSC_THROUGH_ZERO) != 0u;
    let ts = descs[T_STATIC];
    let tp = descs[select(T_ROLL, T_ROLL_ZERO, zero)];
    let tq = descs[select(T_PITCH, T_PITCH_ZERO, zero)];
    let tr = descs[select(T_YAW, T_YAW_ZERO, zero)];
    let trot = descs[select(T_ROTARY, T_ROTARY_SYM, (cfg.flags & F_SYMMETRIC_ROTARY) != 0u)];
    // Alpha located once for its five tables, beta once for the static and rotary tables.
    let ua = descs[T_ALPHA_UNION].a0;
    let uca = locate(ua, alpha, false).i;
    let ub = descs[T_BETA_UNION].a0;
    let ucb = locate(ub, beta, false).i;
    let cell_a = member_cell(ua, uca, UA_COUNT, UA_STATIC, ts.a0, alpha, clamp_on);
    let cell_b = member_cell(ub, ucb, UB_COUNT, UB_STATIC, ts.a1, beta, clamp_on);
    let cell_nb = locate(ts.a1, -beta, clamp_on);
    var c = static_and_controls(cfg, cell_a, cell_b, cell_nb);

    let h = rate_hats(cfg, alpha, ca_, sa_, cb_, sb_, w, v);
    let omega_hat = h.omega;
    let osc = h.osc;
    let full = h.full;

    let pa = member_cell(ua, uca, UA_COUNT, UA_ROLL, tp.a0, alpha, clamp_on);
    let qa = member_cell(ua, uca, UA_COUNT, UA_PITCH, tq.a0, alpha, clamp_on);
    let ra = member_cell(ua, uca, UA_COUNT, UA_YAW, tr.a0, alpha, clamp_on);
    c = c6_axpy(c, cfg.k_osc, osc_term(tp, pa, full.x, osc.x, new_lookup, clamp_on));
    c = c6_axpy(c, cfg.k_osc, osc_term(tq, qa, full.y, osc.y, new_lookup, clamp_on));
    c = c6_axpy(c, cfg.k_osc, osc_term(tr, ra, full.z, osc.z, new_lookup, clamp_on));

    c = c6_axpy(c, cfg.k_rotary, lookup3(
        trot,
        member_cell(ua, uca, UA_COUNT, UA_ROTARY, trot.a0, alpha, clamp_on),
        locate(trot.a1, omega_hat, clamp_on),
        member_cell(ub, ucb, UB_COUNT, UB_ROTARY, trot.a2, beta, clamp_on),
    ));

    // Static asymmetry: offsets of CY, Cl, Cn, quadratic in x = (alpha - 45 deg) / 30 deg.
    let xa = (alpha - 45.0) / 30.0;
    let basis = vec3<f32>(1.0, xa, xa * xa);
    c.f.y = c.f.y + dot(cfg.asym_cy, basis);
    c.m.x = c.m.x + dot(cfg.asym_cl, basis);
    c.m.z = c.m.z + dot(cfg.asym_cn, basis);

    // Moments about the CG: M_cg = M_ref - dr x F, in coefficient form.
    let x = cross(cfg.cg, c.f);
    c.m = c.m - vec3<f32>(x.x / cfg.b, x.y / cfg.cbar, x.z / cfg.b);
    return AeroOut(c, omega_hat, osc, h.kcase);
}

// Control schedules and the recovery criterion per lane: the twins of src/sim/schedule.rs
// (ControlPath, each surface's Actuator), src/sim/recovery.rs (RecoveryTrack::push) and the
// loop of src/sim/scheduled.rs (after_spin), in f32. `integrate` (kernels.wgsl) flies a
// scheduled run's spin as any run, calls rec_begin at its input and rec_step for each step
// after it. Times are counted in steps, as the CPU counts them (step index times dt).

// A scheduled run's bookkeeping: the `REC_*` block of a lane's state and of its result
// (src/gpu/pack.rs); surfaces in the order rudder, left aileron, right aileron, elevator.
struct Rec {
    // The input's step; -1 before it (the spin phase).
    k_in: f32,
    // +1 for a spin to the right, -1 to the left.
    sense: f32,
    // The next entry to apply, and whether the airplane has rotated (|Omega_v| at or above the
    // criterion's rate) since the latest entry took effect (`on = "stopped"` waits for that).
    next: f32,
    rotated: f32,
    // Each surface's actuator: its start step, where it moves from and to (deg), its rate
    // (deg/s; 0 a step).
    k0: vec4<f32>,
    origin: vec4<f32>,
    goal: vec4<f32>,
    rate: vec4<f32>,
    // The criterion's track: samples, the latest signed Omega_v (deg/s), its integral (deg),
    // the altitude at the input and now (ft, down).
    n: f32,
    last_rate: f32,
    integral: f32,
    z_in: f32,
    z: f32,
    // Where the criterion began to hold (sample, -1 none; integral; altitude), and where it
    // began to hold for hold_s (the same).
    cand: vec3<f32>,
    done: vec3<f32>,
    // Samples after the first at which a lookup left its table.
    extrap: f32,
    // The window of what follows: samples, sum of the signed rate, sum of alpha, max |alpha|.
    win: vec4<f32>,
    // The step each entry took effect at (-1 not yet): MAX_GPU_ENTRIES of them.
    applied: vec4<f32>,
}

// The criterion and the schedule's length (`P_REC_*`, `P_SCHED_N`).
struct RecRules {
    entries: u32,
    steps: u32,
    rate: f32,
    alpha: f32,
    hold: f32,
    window: f32,
}

fn rec_new() -> Rec {
    let none = vec3<f32>(-1.0, 0.0, 0.0);
    return Rec(-1.0, 1.0, 0.0, 0.0, vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0),
        vec4<f32>(0.0), 0.0, 0.0, 0.0, 0.0, 0.0, none, none, 0.0, vec4<f32>(0.0),
        vec4<f32>(-1.0));
}

fn load_rec_rules(run: u32, scheduled: bool) -> RecRules {
    if (!scheduled) {
        // A run without a schedule has no P_SCHEDULE.. parameters to read.
        return RecRules(0u, 0u, 0.0, 0.0, 0.0, 0.0);
    }
    return RecRules(
        u32(param(P_SCHED_N, run)),
        u32(param(P_REC_STEPS, run)),
        param(P_REC_RATE, run),
        param(P_REC_ALPHA, run),
        param(P_REC_HOLD, run),
        param(P_REC_WINDOW, run),
    );
}

fn entry_param(run: u32, e: u32, f: u32) -> f32 {
    return param(P_ENTRY + e * E_COUNT + f, run);
}

// The surfaces' positions at step k plus `frac` of a step (0: its start, 0.5: its midpoint):
// `Actuator::at`, each moving from its origin at its start toward its goal at its rate, a step
// where the rate is 0. The steps since each start are counted exactly (integers in f32 below
// 2^24) before the fraction is added, so a midpoint is a midpoint on any step of a run.
fn act_at(r: Rec, k: u32, frac: f32, dt: f32) -> vec4<f32> {
    let since = vec4<f32>(f32(k)) - r.k0 + vec4<f32>(frac);
    let d = r.goal - r.origin;
    let ramp = min(r.rate * (dt * since), abs(d));
    let moved = select(ramp, abs(d), r.rate == vec4<f32>(0.0));
    return select(r.origin + sign(d) * moved, r.origin, since <= vec4<f32>(0.0));
}

// Entry e takes effect at step k (`ControlPath::apply`): each surface it moves goes from where
// it is toward the entry's target for the spin's sense at the entry's rate; the others go on.
fn rec_apply(r: ptr<function, Rec>, run: u32, e: u32, k: u32, dt: f32) {
    let now = act_at(*r, k, 0.0, dt);
    let off = select(E_LEFT, E_RIGHT, (*r).sense > 0.0);
    let goal = vec4<f32>(entry_param(run, e, off), entry_param(run, e, off + 1u),
        entry_param(run, e, off + 2u), entry_param(run, e, off + 3u));
    let bits = u32(entry_param(run, e, E_MOVES));
    let m = vec4<bool>((bits & 1u) != 0u, (bits & 2u) != 0u, (bits & 4u) != 0u, (bits & 8u) != 0u);
    (*r).k0 = select((*r).k0, vec4<f32>(f32(k)), m);
    (*r).origin = select((*r).origin, now, m);
    (*r).goal = select((*r).goal, goal, m);
    (*r).rate = select((*r).rate, vec4<f32>(entry_param(run, e, E_RATE)), m);
    (*r).applied[e] = f32(k);
}

// |Omega_v| at the latest sample below the criterion's rate (`RecoveryTrack::rotation_stopped`).
fn rec_stopped(r: Rec, rules: RecRules) -> bool {
    return r.n > 0.0 && abs(r.last_rate) < rules.rate;
}

// The next sample of the criterion (`RecoveryTrack::push`): Omega_v (deg/s, + right), alpha
// (deg), altitude (ft, down), whether a lookup left its table.
fn rec_push(r: ptr<function, Rec>, rules: RecRules, omega_v: f32, alpha: f32, z: f32, outside: bool, dt: f32) {
    let rate = (*r).sense * omega_v;
    if ((*r).n > 0.0) {
        (*r).integral = (*r).integral + 0.5 * ((*r).last_rate + rate) * dt;
        (*r).extrap = (*r).extrap + select(0.0, 1.0, outside);
    }
    let j = (*r).n;
    (*r).n = j + 1.0;
    (*r).last_rate = rate;
    (*r).z = z;
    // |alpha|: an inverted stall without rotation is no recovery.
    if (abs(rate) < rules.rate && abs(alpha) < rules.alpha) {
        if ((*r).cand.x < 0.0) {
            (*r).cand = vec3<f32>(j, (*r).integral, z);
        }
        if ((*r).done.x < 0.0 && j - (*r).cand.x >= rules.hold) {
            (*r).done = (*r).cand;
        }
    } else {
        (*r).cand.x = -1.0;
    }
    if (j >= rules.window) {
        (*r).win = vec4<f32>((*r).win.x + 1.0, (*r).win.y + rate, (*r).win.z + alpha,
            max((*r).win.w, abs(alpha)));
    }
}

fn out_of(x: f32, a: Axis) -> bool {
    return x < a.lo || x > a.hi;
}

// Whether any lookup at state s leaves its table (`AeroModel::leaves_tables`): alpha and beta
// on the static grid, each forced-oscillation table's alpha and rates, the rotary table's
// alpha, Omega b/2V and beta.
fn leaves_tables(cfg: Config, s: St, f: Flow) -> bool {
    // The rates the lookups take, without the lookups themselves.
    let a = rate_hats(cfg, f.alpha, f.ca, f.sa, f.cb, f.sb, s.w, f.v);
    let full = a.full;
    let new_lookup = (cfg.flags & F_NEW_LOOKUP) != 0u;
    let ts = descs[T_STATIC];
    let tp = descs[T_ROLL];
    let tq = descs[T_PITCH];
    let tr = descs[T_YAW];
    let trot = descs[T_ROTARY];
    var out = out_of(f.alpha, ts.a0) || out_of(f.beta, ts.a1)
        || out_of(f.alpha, tp.a0) || out_of(f.alpha, tq.a0) || out_of(f.alpha, tr.a0)
        || out_of(a.osc.x, tp.a1) || out_of(a.osc.y, tq.a1) || out_of(a.osc.z, tr.a1)
        || out_of(f.alpha, trot.a0) || out_of(a.omega, trot.a1) || out_of(f.beta, trot.a2);
    if (new_lookup) {
        let rest = full - a.osc;
        out = out || out_of(full.x, tp.a1) || out_of(full.y, tq.a1) || out_of(full.z, tr.a1)
            || out_of(rest.x, tp.a1) || out_of(rest.y, tq.a1) || out_of(rest.z, tr.a1);
    }
    return out;
}

// The sample of state s (Omega_v, alpha, altitude, off the tables) into the track.
fn rec_sample(r: ptr<function, Rec>, rules: RecRules, cfg: Config, s: St, dt: f32) {
    let f = flow_of(s.vel);
    rec_push(r, rules, vertical_rate(s) * DEG, f.alpha, s.pos.z, leaves_tables(cfg, s, f), dt);
}

// The input at step k, state s, after the spin whose statistics are `a`: the sense is the
// spin's (its heading's sign; without one, the vertical rate's), entry 0 takes effect, and the
// track takes its first sample, the input's own state.
fn rec_begin(r: ptr<function, Rec>, run: u32, rules: RecRules, cfg: Config, k: u32, s: St, a: Acc, dt: f32) {
    *r = rec_new();
    (*r).k_in = f32(k);
    let right = a.heading > 0.0 || (a.heading == 0.0 && vertical_rate(s) >= 0.0);
    (*r).sense = select(-1.0, 1.0, right);
    let c = vec4<f32>(cfg.rudder, cfg.aileron_left, cfg.aileron_right, cfg.elevator);
    (*r).origin = c;
    (*r).goal = c;
    (*r).z_in = s.pos.z;
    rec_apply(r, run, 0u, k, dt);
    (*r).next = 1.0;
    rec_sample(r, rules, cfg, s, dt);
    (*r).rotated = select(0.0, 1.0, !rec_stopped(*r, rules));
}

// Before step k after the input: the later entries that are due take effect, in order (an
// `after_s` one at its step, an `on = "stopped"` one once a rotation has stopped).
fn rec_due(r: ptr<function, Rec>, run: u32, rules: RecRules, k: u32, dt: f32) {
    for (var e = 1u; e < MAX_GPU_ENTRIES; e = e + 1u) {
        let next = u32((*r).next);
        if (next >= rules.entries) {
            break;
        }
        let trigger = u32(entry_param(run, next, E_TRIGGER));
        let due = (trigger == TRIGGER_AFTER_S && u32(entry_param(run, next, E_STEP)) <= k)
            || (trigger == TRIGGER_STOPPED && (*r).rotated != 0.0 && rec_stopped(*r, rules));
        if (!due) {
            break;
        }
        rec_apply(r, run, next, k, dt);
        (*r).next = f32(next + 1u);
        (*r).rotated = select(0.0, 1.0, !rec_stopped(*r, rules));
    }
}

fn rec_to_array(r: Rec) -> array<f32, REC_COUNT> {
    var a: array<f32, REC_COUNT>;
    a[REC_K_IN] = r.k_in;
    a[REC_SENSE] = r.sense;
    a[REC_NEXT] = r.next;
    a[REC_ROTATED] = r.rotated;
    for (var j = 0u; j < 4u; j = j + 1u) {
        a[REC_ACT_K0 + j] = r.k0[j];
        a[REC_ACT_FROM + j] = r.origin[j];
        a[REC_ACT_TO + j] = r.goal[j];
        a[REC_ACT_RATE + j] = r.rate[j];
        a[REC_WIN + j] = r.win[j];
        a[REC_APPLIED + j] = r.applied[j];
    }
    a[REC_N] = r.n;
    a[REC_LAST_RATE] = r.last_rate;
    a[REC_INTEGRAL] = r.integral;
    a[REC_Z_IN] = r.z_in;
    a[REC_Z] = r.z;
    for (var j = 0u; j < 3u; j = j + 1u) {
        a[REC_CAND + j] = r.cand[j];
        a[REC_DONE + j] = r.done[j];
    }
    a[REC_EXTRAP] = r.extrap;
    return a;
}

fn rec_from_array(a: array<f32, REC_COUNT>) -> Rec {
    var r = rec_new();
    r.k_in = a[REC_K_IN];
    r.sense = a[REC_SENSE];
    r.next = a[REC_NEXT];
    r.rotated = a[REC_ROTATED];
    for (var j = 0u; j < 4u; j = j + 1u) {
        r.k0[j] = a[REC_ACT_K0 + j];
        r.origin[j] = a[REC_ACT_FROM + j];
        r.goal[j] = a[REC_ACT_TO + j];
        r.rate[j] = a[REC_ACT_RATE + j];
        r.win[j] = a[REC_WIN + j];
        r.applied[j] = a[REC_APPLIED + j];
    }
    r.n = a[REC_N];
    r.last_rate = a[REC_LAST_RATE];
    r.integral = a[REC_INTEGRAL];
    r.z_in = a[REC_Z_IN];
    r.z = a[REC_Z];
    for (var j = 0u; j < 3u; j = j + 1u) {
        r.cand[j] = a[REC_CAND + j];
        r.done[j] = a[REC_DONE + j];
    }
    r.extrap = a[REC_EXTRAP];
    return r;
}

// Entry points. `integrate` advances every lane by disp.step_count RK4 steps, keeping state
// and statistics on the device between dispatches and refilling a lane from the run queue
// as its run ends; `coefficients` evaluates the model at given states (for verification
// against the CPU; there lanes = runs = points).

fn sv(k: u32, i: u32) -> f32 {
    return state[k * disp.lanes + i];
}

fn set_sv(k: u32, i: u32, v: f32) {
    state[k * disp.lanes + i] = v;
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

// The accumulator at state base b (S_ACC, S_BLOCK or S_BELOW) of lane i.
fn load_acc(b: u32, i: u32) -> Acc {
    return Acc(
        sv(b + A_N, i),
        vec2<f32>(sv(b + A_ALPHA, i), sv(b + A_ALPHA + 1u, i)),
        vec2<f32>(sv(b + A_BETA, i), sv(b + A_BETA + 1u, i)),
        vec2<f32>(sv(b + A_RATE, i), sv(b + A_RATE + 1u, i)),
        vec2<f32>(sv(b + A_SPEED, i), sv(b + A_SPEED + 1u, i)),
        sv(b + A_HEADING, i),
        sv(b + A_FIRST_T, i),
        sv(b + A_LAST_T, i),
        sv(b + A_LAST_VRATE, i),
        sv(b + A_N_POS, i),
        sv(b + A_N_NEG, i),
        sv(b + A_LAST_CROSSING, i),
        sv(b + A_NEXT_TURN, i),
        vec3<f32>(sv(b + A_TURNS, i), sv(b + A_TURNS + 1u, i), sv(b + A_TURNS + 2u, i)),
    );
}

fn store_acc(b: u32, i: u32, a: Acc) {
    set_sv(b + A_N, i, a.n);
    set_sv(b + A_ALPHA, i, a.alpha.x);
    set_sv(b + A_ALPHA + 1u, i, a.alpha.y);
    set_sv(b + A_BETA, i, a.beta.x);
    set_sv(b + A_BETA + 1u, i, a.beta.y);
    set_sv(b + A_RATE, i, a.rate.x);
    set_sv(b + A_RATE + 1u, i, a.rate.y);
    set_sv(b + A_SPEED, i, a.speed.x);
    set_sv(b + A_SPEED + 1u, i, a.speed.y);
    set_sv(b + A_HEADING, i, a.heading);
    set_sv(b + A_FIRST_T, i, a.first_t);
    set_sv(b + A_LAST_T, i, a.last_t);
    set_sv(b + A_LAST_VRATE, i, a.last_vrate);
    set_sv(b + A_N_POS, i, a.n_pos);
    set_sv(b + A_N_NEG, i, a.n_neg);
    set_sv(b + A_LAST_CROSSING, i, a.last_crossing);
    set_sv(b + A_NEXT_TURN, i, a.next_turn);
    set_sv(b + A_TURNS, i, a.turns.x);
    set_sv(b + A_TURNS + 1u, i, a.turns.y);
    set_sv(b + A_TURNS + 2u, i, a.turns.z);
}

fn set_rv(k: u32, run: u32, v: f32) {
    results[k * disp.runs + run] = v;
}

// A finished run's result: how it ended, its steps, its characteristics' accumulator, its
// final state.
fn store_result(run: u32, status: u32, steps: u32, a: Acc, s: St) {
    set_rv(R_STATUS, run, f32(status));
    set_rv(R_STEPS, run, f32(steps));
    let b = R_ACC;
    set_rv(b + A_N, run, a.n);
    set_rv(b + A_ALPHA, run, a.alpha.x);
    set_rv(b + A_ALPHA + 1u, run, a.alpha.y);
    set_rv(b + A_BETA, run, a.beta.x);
    set_rv(b + A_BETA + 1u, run, a.beta.y);
    set_rv(b + A_RATE, run, a.rate.x);
    set_rv(b + A_RATE + 1u, run, a.rate.y);
    set_rv(b + A_SPEED, run, a.speed.x);
    set_rv(b + A_SPEED + 1u, run, a.speed.y);
    set_rv(b + A_HEADING, run, a.heading);
    set_rv(b + A_FIRST_T, run, a.first_t);
    set_rv(b + A_LAST_T, run, a.last_t);
    set_rv(b + A_LAST_VRATE, run, a.last_vrate);
    set_rv(b + A_N_POS, run, a.n_pos);
    set_rv(b + A_N_NEG, run, a.n_neg);
    set_rv(b + A_LAST_CROSSING, run, a.last_crossing);
    set_rv(b + A_NEXT_TURN, run, a.next_turn);
    set_rv(b + A_TURNS, run, a.turns.x);
    set_rv(b + A_TURNS + 1u, run, a.turns.y);
    set_rv(b + A_TURNS + 2u, run, a.turns.z);
    let x = R_STATE;
    set_rv(x, run, s.pos.x);
    set_rv(x + 1u, run, s.pos.y);
    set_rv(x + 2u, run, s.pos.z);
    set_rv(x + 3u, run, s.vel.x);
    set_rv(x + 4u, run, s.vel.y);
    set_rv(x + 5u, run, s.vel.z);
    set_rv(x + 6u, run, s.q.x);
    set_rv(x + 7u, run, s.q.y);
    set_rv(x + 8u, run, s.q.z);
    set_rv(x + 9u, run, s.q.w);
    set_rv(x + 10u, run, s.w.x);
    set_rv(x + 11u, run, s.w.y);
    set_rv(x + 12u, run, s.w.z);
}

// A scheduled run's bookkeeping in lane i's state, and at its end in its result.
fn load_rec(i: u32) -> Rec {
    var a: array<f32, REC_COUNT>;
    for (var x = 0u; x < REC_COUNT; x = x + 1u) {
        a[x] = sv(S_REC + x, i);
    }
    return rec_from_array(a);
}

fn store_rec(i: u32, r: Rec) {
    let a = rec_to_array(r);
    for (var x = 0u; x < REC_COUNT; x = x + 1u) {
        set_sv(S_REC + x, i, a[x]);
    }
}

fn store_rec_result(run: u32, r: Rec) {
    let a = rec_to_array(r);
    for (var x = 0u; x < REC_COUNT; x = x + 1u) {
        set_rv(R_REC + x, run, a[x]);
    }
}

fn iv(k: u32, run: u32) -> f32 {
    return init[k * disp.runs + run];
}

// A run's initial state (State::to_array's order).
fn init_state(run: u32) -> St {
    return St(
        vec3<f32>(iv(0u, run), iv(1u, run), iv(2u, run)),
        vec3<f32>(iv(3u, run), iv(4u, run), iv(5u, run)),
        vec4<f32>(iv(6u, run), iv(7u, run), iv(8u, run), iv(9u, run)),
        vec3<f32>(iv(10u, run), iv(11u, run), iv(12u, run)),
    );
}

// The next run of the queue, plus one; 0 when the queue is empty. The load first keeps the
// counter from growing once the queue is empty (at most lanes past it, never wrapping).
fn take_run() -> u32 {
    if (atomicLoad(&counters[C_NEXT]) >= disp.runs) {
        return 0u;
    }
    let r = atomicAdd(&counters[C_NEXT], 1u);
    if (r >= disp.runs) {
        return 0u;
    }
    return r + 1u;
}

// Everything a lane reads of its run's parameters, once per dispatch and per run taken.
struct RunParams {
    cfg: Config,
    body: Body,
    th: Thresholds,
    rules: SettleRules,
    settle: bool,
    dt: f32,
    window_start: u32,
    total: u32,
    max_speed: f32,
    max_rate: f32,
    // A control schedule (F_SCHEDULED): its input's trigger, and the rest of it with the
    // recovery criterion.
    scheduled: bool,
    input_trigger: u32,
    rec: RecRules,
    // The first pass of an after_turns run: its turns (-1 for any other run).
    stop_turns: f32,
}

fn load_run(run: u32) -> RunParams {
    let scheduled = (u32(param(P_FLAGS, run)) & F_SCHEDULED) != 0u;
    var input_trigger = TRIGGER_AFTER_S;
    if (scheduled) {
        input_trigger = u32(entry_param(run, 0u, E_TRIGGER));
    }
    return RunParams(
        load_config(run),
        Body(
            param(P_MASS, run), param(P_IXX, run), param(P_IYY, run), param(P_IZZ, run),
            param(P_IXZ, run), param(P_HALF_RHO_S, run),
            vec3<f32>(param(P_TETHER, run), param(P_TETHER + 1u, run), param(P_TETHER + 2u, run)),
        ),
        load_thresholds(run),
        load_settle_rules(run),
        param(P_SETTLE, run) != 0.0,
        param(P_DT, run),
        u32(param(P_WINDOW_START, run)),
        u32(param(P_TOTAL_STEPS, run)),
        param(P_MAX_SPEED, run),
        param(P_MAX_RATE, run),
        scheduled,
        input_trigger,
        load_rec_rules(run, scheduled),
        param(P_STOP_TURNS, run),
    );
}

// How state s ends its run, if it does: non-finite, too fast, or spinning too fast
// (`sim::run::divergence`); END_DURATION where it goes on.
fn divergence_of(s: St, p: RunParams) -> u32 {
    if (!st_finite(s)) {
        return END_NON_FINITE;
    } else if (length(s.vel) > p.max_speed) {
        return END_SPEED;
    } else if (length(s.w) > p.max_rate) {
        return END_RATE;
    }
    return END_DURATION;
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

// Each lane takes step_count RK4 steps of the run it holds. A run ends divergent, settled
// (stop = "settled") or at its last step: its result goes to `results` and the lane takes the
// next run of the queue at once, so no lane idles while runs wait. A run with a control
// schedule flies its spin up to its input (its `after_s` step, or where it settles), then
// `[recovery] max_s` more with the schedule's controls (`Rec`, recovery.wgsl).
@compute @workgroup_size(WORKGROUP_SIZE)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>,
             @builtin(workgroup_id) wid: vec3<u32>) {
    let i = gid.x;
    if (i >= disp.lanes) {
        return;
    }
    // A lane retired (the queue was empty when its run ended) stays so.
    let slot_run = sv(S_RUN, i);
    if (slot_run < 0.0) {
        return;
    }
    var held = u32(slot_run);
    var s: St;
    var acc = acc_new();
    var st = settle_new();
    var rc = rec_new();
    var turn_int = 0.0;
    var turn_last = 0.0;
    var step = 0u;
    if (held == 0u) {
        held = take_run();
        if (held == 0u) {
            set_sv(S_RUN, i, -1.0);
            return;
        }
        s = init_state(held - 1u);
        turn_last = vertical_rate(s);
    } else {
        s = load_state(i);
        acc = load_acc(S_ACC, i);
        st.block = load_acc(S_BLOCK, i);
        st.below = load_acc(S_BELOW, i);
        st.block_on = sv(S_BLOCK_ON, i) != 0.0;
        st.below_on = sv(S_BELOW_ON, i) != 0.0;
        st.done = u32(sv(S_BLOCKS_DONE, i));
        step = u32(sv(S_STEP, i));
        turn_int = sv(S_TURN_INT, i);
        turn_last = sv(S_TURN_LAST, i);
    }
    // This lane's workgroup had work in this dispatch.
    let group = wid.x;
    atomicOr(&counters[C_BUSY + disp.slot * disp.busy_words + group / 32u], 1u << (group % 32u));
    var run = held - 1u;
    var p = load_run(run);
    if (p.scheduled && slot_run != 0.0) {
        rc = load_rec(i);
    }
    for (var k = 0u; k < disp.step_count; k = k + 1u) {
        var ended = true;
        var status = END_DURATION;
        // After a scheduled run's input (`scheduled::after_spin`), the steps run to max_s past
        // it, each with the entries due and the controls of the step, and are sampled by the
        // recovery criterion; before it, the spin's statistics take them. One RK4 call site
        // for both: the kernel's size, and so its compile time, is the model's.
        let after_input = rc.k_in >= 0.0;
        var end = p.total;
        if (after_input) {
            end = u32(rc.k_in) + p.rec.steps;
        }
        if (step < end && !after_input && p.stop_turns >= 0.0
            && abs(turn_int) * DEG / 360.0 >= p.stop_turns) {
            // The first pass of an after_turns run: its turns have come up before this step.
            status = END_TURNS;
        } else if (step < end) {
            if (after_input) {
                rec_due(&rc, run, p.rec, step, p.dt);
                p.cfg = with_controls(p.cfg, act_at(rc, step, 0.5, p.dt));
            }
            step = step + 1u;
            s = rk4_step(p.cfg, p.body, s, p.dt);
            ended = false;
            status = divergence_of(s, p);
            if (status != END_DURATION) {
                ended = true;
            } else if (after_input) {
                rec_sample(&rc, p.rec, p.cfg, s, p.dt);
                if (!rec_stopped(rc, p.rec)) {
                    rc.rotated = 1.0;
                }
            } else {
                let vr = vertical_rate(s);
                if (p.stop_turns >= 0.0) {
                    // The trapezoid rule over the steps, as `scheduled::step_of_turns` counts.
                    turn_int = turn_int + 0.5 * (turn_last + vr) * p.dt;
                    turn_last = vr;
                }
                if (step >= p.window_start || p.settle) {
                    let f = flow_of(s.vel);
                    let rate = length(s.w) * p.cfg.b / (2.0 * max(f.v, MIN_AIRSPEED_FPS));
                    let t = f32(step) * p.dt;
                    if (step >= p.window_start) {
                        acc = acc_push(acc, t, f.alpha, f.beta, rate, f.v, vr);
                    }
                    if (p.settle && settle_push(&st, i, p.rules, p.th, t, f.alpha, f.beta, rate, f.v, vr)) {
                        status = END_SETTLED;
                        acc = st.decided;
                        ended = true;
                    }
                }
            }
            ended = ended || step >= end;
        }
        // A scheduled run's input: at its step (the spin flown to it), or where it settles
        // before its last step. A spin that diverges, or does not settle before its duration
        // ends under on = "settled", has none (as `scheduled::after_spin` counts).
        if (ended && p.scheduled && rc.k_in < 0.0
            && ((status == END_SETTLED && p.input_trigger == TRIGGER_SETTLED && step < p.total)
                || (status == END_DURATION && p.input_trigger == TRIGGER_AFTER_S))) {
            rec_begin(&rc, run, p.rec, p.cfg, step, s, acc, p.dt);
            ended = false;
        }
        if (ended) {
            store_result(run, status, step, acc, s);
            if (p.scheduled) {
                store_rec_result(run, rc);
            }
            atomicAdd(&counters[C_DONE], 1u);
            held = take_run();
            if (held == 0u) {
                set_sv(S_RUN, i, -1.0);
                return;
            }
            run = held - 1u;
            p = load_run(run);
            s = init_state(run);
            acc = acc_new();
            st = settle_new();
            rc = rec_new();
            turn_int = 0.0;
            turn_last = vertical_rate(s);
            step = 0u;
        }
    }
    if (p.scheduled) {
        store_rec(i, rc);
    }
    set_sv(S_TURN_INT, i, turn_int);
    set_sv(S_TURN_LAST, i, turn_last);
    set_sv(S_RUN, i, f32(held));
    set_sv(S_STEP, i, f32(step));
    store_state(i, s);
    store_acc(S_ACC, i, acc);
    store_acc(S_BLOCK, i, st.block);
    store_acc(S_BELOW, i, st.below);
    set_sv(S_BLOCK_ON, i, select(0.0, 1.0, st.block_on));
    set_sv(S_BELOW_ON, i, select(0.0, 1.0, st.below_on));
    set_sv(S_BLOCKS_DONE, i, f32(st.done));
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn coefficients(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= disp.lanes) {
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

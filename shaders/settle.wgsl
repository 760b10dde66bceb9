// Early termination (`stop = "settled"`): the twin of src/sim/settle.rs (Settler) in f32, one
// lane at a time. Blocks of whole turns of spin heading from start_s on; once the latest blocks
// (the stretch whose batch-means standard errors are smallest, among starts in the older half:
// the MSER cut) carry one spin label within the tolerances, the run is decided. A stall
// threshold undershoot held for recovered_s decides it too. The finished blocks live in the
// lane's ring in `blocks`; the block being filled and the stretch below the threshold in the
// lane's state (S_BLOCK, S_BELOW).

// The rules (SettleRules, P_SETTLE_START_S .. P_RECOVERED_S).
struct SettleRules {
    start_s: f32,
    block_turns: f32,
    block_s: f32,
    min_blocks: u32,
    max_blocks: u32,
    se_mean_alpha: f32,
    se_mean_rate: f32,
    recovered_s: f32,
}

fn load_settle_rules(run: u32) -> SettleRules {
    return SettleRules(
        param(P_SETTLE_START_S, run),
        param(P_BLOCK_TURNS, run),
        param(P_BLOCK_S, run),
        u32(param(P_MIN_BLOCKS, run)),
        // The ring holds at most block_cap blocks.
        min(u32(param(P_MAX_BLOCKS, run)), disp.block_cap),
        param(P_SE_MEAN_ALPHA, run),
        param(P_SE_MEAN_RATE, run),
        param(P_RECOVERED_S, run),
    );
}

// What the rule carries between steps.
struct Settle {
    block_on: bool,
    block: Acc,
    below_on: bool,
    below: Acc,
    // Blocks finished so far; the ring keeps the latest max_blocks.
    done: u32,
    // The decided stretch's accumulator, once decided.
    decided: Acc,
}

fn settle_new() -> Settle {
    var st: Settle;
    st.block = acc_new();
    st.below = acc_new();
    st.decided = acc_new();
    return st;
}

fn bv(lane: u32, slot: u32, k: u32) -> f32 {
    return blocks[(slot * B_COUNT + k) * disp.lanes + lane];
}

fn set_bv(lane: u32, slot: u32, k: u32, v: f32) {
    blocks[(slot * B_COUNT + k) * disp.lanes + lane] = v;
}

fn block_acc(lane: u32, slot: u32) -> Acc {
    let b = B_ACC;
    return Acc(
        bv(lane, slot, b + A_N),
        vec2<f32>(bv(lane, slot, b + A_ALPHA), bv(lane, slot, b + A_ALPHA + 1u)),
        vec2<f32>(bv(lane, slot, b + A_BETA), bv(lane, slot, b + A_BETA + 1u)),
        vec2<f32>(bv(lane, slot, b + A_RATE), bv(lane, slot, b + A_RATE + 1u)),
        vec2<f32>(bv(lane, slot, b + A_SPEED), bv(lane, slot, b + A_SPEED + 1u)),
        bv(lane, slot, b + A_HEADING),
        bv(lane, slot, b + A_FIRST_T),
        bv(lane, slot, b + A_LAST_T),
        bv(lane, slot, b + A_LAST_VRATE),
        bv(lane, slot, b + A_N_POS),
        bv(lane, slot, b + A_N_NEG),
        bv(lane, slot, b + A_LAST_CROSSING),
        bv(lane, slot, b + A_NEXT_TURN),
        vec3<f32>(bv(lane, slot, b + A_TURNS), bv(lane, slot, b + A_TURNS + 1u),
                  bv(lane, slot, b + A_TURNS + 2u)),
    );
}

fn store_block(lane: u32, slot: u32, a: Acc, label: f32) {
    let b = B_ACC;
    set_bv(lane, slot, B_MEAN_ALPHA, a.alpha.x);
    set_bv(lane, slot, B_MEAN_RATE, a.rate.x);
    set_bv(lane, slot, B_LABEL, label);
    set_bv(lane, slot, b + A_N, a.n);
    set_bv(lane, slot, b + A_ALPHA, a.alpha.x);
    set_bv(lane, slot, b + A_ALPHA + 1u, a.alpha.y);
    set_bv(lane, slot, b + A_BETA, a.beta.x);
    set_bv(lane, slot, b + A_BETA + 1u, a.beta.y);
    set_bv(lane, slot, b + A_RATE, a.rate.x);
    set_bv(lane, slot, b + A_RATE + 1u, a.rate.y);
    set_bv(lane, slot, b + A_SPEED, a.speed.x);
    set_bv(lane, slot, b + A_SPEED + 1u, a.speed.y);
    set_bv(lane, slot, b + A_HEADING, a.heading);
    set_bv(lane, slot, b + A_FIRST_T, a.first_t);
    set_bv(lane, slot, b + A_LAST_T, a.last_t);
    set_bv(lane, slot, b + A_LAST_VRATE, a.last_vrate);
    set_bv(lane, slot, b + A_N_POS, a.n_pos);
    set_bv(lane, slot, b + A_N_NEG, a.n_neg);
    set_bv(lane, slot, b + A_LAST_CROSSING, a.last_crossing);
    set_bv(lane, slot, b + A_NEXT_TURN, a.next_turn);
    set_bv(lane, slot, b + A_TURNS, a.turns.x);
    set_bv(lane, slot, b + A_TURNS + 1u, a.turns.y);
    set_bv(lane, slot, b + A_TURNS + 2u, a.turns.z);
}

// Takes the sample at time t; true once the run is decided (st.decided then holds the
// characteristics' accumulator).
fn settle_push(st: ptr<function, Settle>, lane: u32, r: SettleRules, th: Thresholds, t: f32,
               alpha: f32, beta: f32, rate: f32, speed: f32, vrate: f32) -> bool {
    if (t < r.start_s) {
        return false;
    }
    // Recovered: the wing unstalled long enough.
    if (alpha < th.min_alpha) {
        if (!(*st).below_on) {
            (*st).below = acc_new();
            (*st).below_on = true;
        }
        (*st).below = acc_push((*st).below, t, alpha, beta, rate, speed, vrate);
        if (acc_span((*st).below) >= r.recovered_s) {
            (*st).decided = (*st).below;
            return true;
        }
    } else {
        (*st).below_on = false;
    }
    // Spins: blocks of whole turns.
    if (!(*st).block_on) {
        (*st).block = acc_push(acc_new(), t, alpha, beta, rate, speed, vrate);
        (*st).block_on = true;
        return false;
    }
    let before = acc_whole_turns((*st).block);
    (*st).block = acc_push((*st).block, t, alpha, beta, rate, speed, vrate);
    let turns = acc_whole_turns((*st).block);
    if (!(turns > before && turns >= r.block_turns && acc_span((*st).block) >= r.block_s)) {
        return false;
    }
    store_block(lane, (*st).done % r.max_blocks, (*st).block, acc_label((*st).block, th));
    (*st).done = (*st).done + 1u;
    (*st).block = acc_continuing(t, vrate);
    return settle_decide(st, lane, r, th);
}

// Settler::decide: the stretch blocks[d..] with the smallest standard error (over the
// tolerances) among d in the older half, if it is within them and of one spin label.
fn settle_decide(st: ptr<function, Settle>, lane: u32, r: SettleRules, th: Thresholds) -> bool {
    let k = min((*st).done, r.max_blocks);
    if (k < r.min_blocks) {
        return false;
    }
    let first = (*st).done - k; // the oldest kept block, counted from the run's first
    let dmax = min(k / 2u, k - r.min_blocks);
    // Newest to oldest: Welford over the suffix blocks[j..], scored where j <= dmax; ties go
    // to the smaller j, as min_by takes the first of equals.
    let unscored = 3.0e38;
    var best = unscored;
    var best_d = 0u;
    var best_uniform = false;
    var n = 0.0;
    var ma = vec2<f32>(0.0, 0.0);
    var mr = vec2<f32>(0.0, 0.0);
    var uniform = true;
    var later_label = 0.0;
    for (var jj = 0u; jj < k; jj = jj + 1u) {
        let j = k - 1u - jj;
        let slot = (first + j) % r.max_blocks;
        let label = bv(lane, slot, B_LABEL);
        n = n + 1.0;
        ma = welford(ma, n, bv(lane, slot, B_MEAN_ALPHA));
        mr = welford(mr, n, bv(lane, slot, B_MEAN_RATE));
        if (jj > 0u && label != later_label) {
            uniform = false;
        }
        later_label = label;
        if (j <= dmax) {
            let se_a = sqrt(max(ma.y / (n - 1.0), 0.0) / n);
            let se_r = sqrt(max(mr.y / (n - 1.0), 0.0) / n);
            var score = max(se_a / r.se_mean_alpha, se_r / r.se_mean_rate);
            if (!(score <= unscored)) {
                score = unscored;
            }
            if (score <= best) {
                best = score;
                best_d = j;
                best_uniform = uniform && label >= 0.0;
            }
        }
    }
    if (best > 1.0 || !best_uniform) {
        return false;
    }
    let slot0 = (first + best_d) % r.max_blocks;
    let label = bv(lane, slot0, B_LABEL);
    var merged = block_acc(lane, slot0);
    for (var j = best_d + 1u; j < k; j = j + 1u) {
        merged = acc_merge(merged, block_acc(lane, (first + j) % r.max_blocks));
    }
    if (f32(acc_mode(merged, th)) != floor(label / 3.0)) {
        return false;
    }
    (*st).decided = merged;
    return true;
}

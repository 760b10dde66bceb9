// Window statistics: the twin of src/sim/spin.rs (SpinAccumulator: push, merge, finish's
// label) in f32. Running means and variances (Welford), spin heading by the trapezoid rule,
// durations of complete turns. Its components in a buffer are the A_* of the prelude.

struct Acc {
    n: f32,
    alpha: vec2<f32>, // mean, m2
    beta: vec2<f32>,
    rate: vec2<f32>,
    speed: vec2<f32>,
    heading: f32,
    first_t: f32,
    last_t: f32,
    last_vrate: f32,
    n_pos: f32,
    n_neg: f32,
    last_crossing: f32,
    next_turn: f32,
    turns: vec3<f32>, // n, mean, m2
}

// An accumulator with no sample (SpinAccumulator::new): last_t < 0 says so.
fn acc_new() -> Acc {
    var a: Acc;
    a.last_t = -1.0;
    a.next_turn = 1.0;
    return a;
}

// An empty accumulator that goes on from the sample at time t with vertical rate vrate, the
// last of an earlier one (SpinAccumulator::continuing).
fn acc_continuing(t: f32, vrate: f32) -> Acc {
    var a = acc_new();
    a.first_t = t;
    a.last_t = t;
    a.last_vrate = vrate;
    a.last_crossing = t;
    return a;
}

// Whole turns of spin heading since the accumulator began (SpinAccumulator::whole_turns).
fn acc_whole_turns(a: Acc) -> f32 {
    return max(a.next_turn - 1.0, 0.0);
}

// Seconds from the first sample (or the one it continues from) to the last.
fn acc_span(a: Acc) -> f32 {
    if (a.last_t < 0.0) {
        return 0.0;
    }
    return a.last_t - a.first_t;
}

// Chan et al.'s pairwise update (Running::merge): (mean, m2) of na samples then nb.
fn running_merge(na: f32, a: vec2<f32>, nb: f32, b: vec2<f32>) -> vec2<f32> {
    let n = na + nb;
    if (n == 0.0) {
        return vec2<f32>(0.0, 0.0);
    }
    let d = b.x - a.x;
    return vec2<f32>(a.x + d * nb / n, a.y + b.y + d * d * na * nb / n);
}

// One accumulator over a's span then b's, b begun with acc_continuing from a's last sample
// (SpinAccumulator::merge).
fn acc_merge(a: Acc, b: Acc) -> Acc {
    var m: Acc;
    m.n = a.n + b.n;
    m.alpha = running_merge(a.n, a.alpha, b.n, b.alpha);
    m.beta = running_merge(a.n, a.beta, b.n, b.beta);
    m.rate = running_merge(a.n, a.rate, b.n, b.rate);
    m.speed = running_merge(a.n, a.speed, b.n, b.speed);
    m.heading = a.heading + b.heading;
    m.first_t = a.first_t;
    m.last_t = b.last_t;
    m.last_vrate = b.last_vrate;
    m.n_pos = a.n_pos + b.n_pos;
    m.n_neg = a.n_neg + b.n_neg;
    m.last_crossing = b.last_crossing;
    m.next_turn = floor(abs(m.heading) / TAU) + 1.0;
    let t = running_merge(a.turns.x, a.turns.yz, b.turns.x, b.turns.yz);
    m.turns = vec3<f32>(a.turns.x + b.turns.x, t.x, t.y);
    return m;
}

// The mode thresholds (ModeThresholds, P_MIN_TURNS .. P_STEADY_RMS_RATE_RATIO).
struct Thresholds {
    min_turns: f32,
    min_spin_rate: f32,
    min_alpha: f32,
    flat_alpha: f32,
    max_reversed: f32,
    erratic_rms_alpha: f32,
    steady_rms_alpha: f32,
    steady_rms_beta: f32,
    steady_rms_rate_ratio: f32,
}

fn load_thresholds(run: u32) -> Thresholds {
    return Thresholds(
        param(P_MIN_TURNS, run),
        param(P_MIN_SPIN_RATE, run),
        param(P_MIN_ALPHA, run),
        param(P_FLAT_ALPHA, run),
        param(P_MAX_REVERSED, run),
        param(P_ERRATIC_RMS_ALPHA, run),
        param(P_STEADY_RMS_ALPHA, run),
        param(P_STEADY_RMS_BETA, run),
        param(P_STEADY_RMS_RATE_RATIO, run),
    );
}

fn rms_of(m: vec2<f32>, n: f32) -> f32 {
    if (n == 0.0) {
        return 0.0;
    }
    return sqrt(max(m.y / n, 0.0));
}

// The mode of the accumulator's span (SpinAccumulator::finish's label): MODE_* of the prelude.
fn acc_mode(a: Acc, th: Thresholds) -> u32 {
    if (a.n == 0.0) {
        return MODE_NONE;
    }
    let rms_alpha = rms_of(a.alpha, a.n);
    let rms_beta = rms_of(a.beta, a.n);
    let rms_rate = rms_of(a.rate, a.n);
    // Every value finish() reports must be finite (SpinCharacteristics::all_finite), each
    // tested on its own: max() may drop a NaN.
    let finite = is_finite_f(a.alpha.x) && is_finite_f(rms_alpha)
        && is_finite_f(a.beta.x) && is_finite_f(rms_beta)
        && is_finite_f(a.rate.x) && is_finite_f(rms_rate)
        && is_finite_f(a.speed.x) && is_finite_f(rms_of(a.speed, a.n))
        && is_finite_f(a.heading) && is_finite_f(acc_span(a))
        && is_finite_f(rms_of(a.turns.yz, a.turns.x));
    if (!finite) {
        return MODE_DIVERGENT;
    }
    let turns = abs(a.heading) / TAU;
    var against = 0.0;
    if (a.heading > 0.0) {
        against = a.n_neg;
    } else if (a.heading < 0.0) {
        against = a.n_pos;
    }
    let reversed = against / a.n;
    if (turns < th.min_turns || a.rate.x < th.min_spin_rate) {
        return MODE_NONE;
    }
    if (a.alpha.x < th.min_alpha) {
        if (reversed > th.max_reversed) {
            return MODE_NONE;
        }
        return MODE_SPIRAL_DIVE;
    }
    if (reversed > th.max_reversed || rms_alpha > th.erratic_rms_alpha) {
        return MODE_ERRATIC;
    }
    if (a.alpha.x >= th.flat_alpha) {
        return MODE_FLAT;
    }
    if (rms_alpha < th.steady_rms_alpha && rms_beta < th.steady_rms_beta
        && rms_rate < th.steady_rms_rate_ratio * a.rate.x) {
        return MODE_STEEP_NONOSCILLATORY;
    }
    return MODE_OSCILLATORY;
}

// The settle rule's label of a block: mode * 3 + direction (0 none, 1 left, 2 right) where it
// is a spin (Mode::is_spin), else -1.
fn acc_label(a: Acc, th: Thresholds) -> f32 {
    let mode = acc_mode(a, th);
    if (mode != MODE_OSCILLATORY && mode != MODE_STEEP_NONOSCILLATORY && mode != MODE_FLAT) {
        return -1.0;
    }
    var dir = 0.0;
    if (a.heading > 0.0) {
        dir = 2.0;
    } else if (a.heading < 0.0) {
        dir = 1.0;
    }
    return f32(mode) * 3.0 + dir;
}

fn welford(m: vec2<f32>, n: f32, x: f32) -> vec2<f32> {
    let d = x - m.x;
    let mean = m.x + d / n;
    return vec2<f32>(mean, m.y + d * (x - mean));
}

// Records the crossing of the next whole turn within this step, if there is one.
fn turn_crossing(a_in: Acc, turns0: f32, turns1: f32, dt: f32) -> Acc {
    var a = a_in;
    if (turns1 >= a.next_turn && turns1 > turns0) {
        let f = (a.next_turn - turns0) / (turns1 - turns0);
        let tc = a.last_t + f * dt;
        let dur = tc - a.last_crossing;
        a.turns.x = a.turns.x + 1.0;
        let d = dur - a.turns.y;
        a.turns.y = a.turns.y + d / a.turns.x;
        a.turns.z = a.turns.z + d * (dur - a.turns.y);
        a.last_crossing = tc;
        a.next_turn = a.next_turn + 1.0;
    }
    return a;
}

fn acc_push(a_in: Acc, t: f32, alpha: f32, beta: f32, rate: f32, speed: f32, vrate: f32) -> Acc {
    var a = a_in;
    a.n = a.n + 1.0;
    a.alpha = welford(a.alpha, a.n, alpha);
    a.beta = welford(a.beta, a.n, beta);
    a.rate = welford(a.rate, a.n, rate);
    a.speed = welford(a.speed, a.n, speed);
    if (vrate > 0.0) {
        a.n_pos = a.n_pos + 1.0;
    } else if (vrate < 0.0) {
        a.n_neg = a.n_neg + 1.0;
    }
    if (a.last_t < 0.0) {
        a.first_t = t;
        a.last_crossing = t;
    } else {
        let dt = t - a.last_t;
        let h0 = a.heading;
        a.heading = a.heading + 0.5 * dt * (a.last_vrate + vrate);
        let turns0 = abs(h0) / TAU;
        let turns1 = abs(a.heading) / TAU;
        // A step turns the heading by far less than a turn: two checks, no loop (lavapipe
        // counts loop iterations).
        a = turn_crossing(a, turns0, turns1, dt);
        a = turn_crossing(a, turns0, turns1, dt);
    }
    a.last_t = t;
    a.last_vrate = vrate;
    return a;
}

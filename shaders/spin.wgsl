// Window statistics: the twin of src/sim/spin.rs (SpinAccumulator::push) in f32. Running means and
// variances (Welford), spin heading by the trapezoid rule, durations of complete turns.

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
    if (a.n == 1.0) {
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

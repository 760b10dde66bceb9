// Rigid-body equations and RK4: the twin of src/sim/dynamics.rs (derivative, rk4_step) in f32.

struct St {
    pos: vec3<f32>,
    vel: vec3<f32>,
    q: vec4<f32>,
    w: vec3<f32>,
}

struct Body {
    mass: f32,
    ixx: f32,
    iyy: f32,
    izz: f32,
    ixz: f32,
    half_rho_s: f32,
    // A tether (effects): rearward and down force, lb, at arm ft above the CG.
    tether: vec3<f32>,
}

// Rows of the earth-to-body direction cosine matrix of a unit quaternion.
struct Dcm {
    r0: vec3<f32>,
    r1: vec3<f32>,
    r2: vec3<f32>,
}

fn dcm(q: vec4<f32>) -> Dcm {
    let q0 = q.x;
    let q1 = q.y;
    let q2 = q.z;
    let q3 = q.w;
    return Dcm(
        vec3<f32>(q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 + q0 * q3), 2.0 * (q1 * q3 - q0 * q2)),
        vec3<f32>(2.0 * (q1 * q2 - q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2.0 * (q2 * q3 + q0 * q1)),
        vec3<f32>(2.0 * (q1 * q3 + q0 * q2), 2.0 * (q2 * q3 - q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
    );
}

// Angle of attack and sideslip (deg) and direction cosines from the body velocity.
struct Flow {
    alpha: f32,
    beta: f32,
    ca: f32,
    sa: f32,
    cb: f32,
    sb: f32,
    v: f32,
}

fn flow_of(vel: vec3<f32>) -> Flow {
    let v = length(vel);
    let inv = select(0.0, 1.0 / v, v > 0.0);
    let sb = clamp(vel.y * inv, -1.0, 1.0);
    let uw = sqrt(vel.x * vel.x + vel.z * vel.z);
    var ca = 1.0;
    var sa = 0.0;
    if (uw > 0.0) {
        ca = vel.x / uw;
        sa = vel.z / uw;
    }
    return Flow(atan2(vel.z, vel.x) * DEG, asin(sb) * DEG, ca, sa, uw * inv, sb, v);
}

fn derivative(cfg: Config, body: Body, s: St) -> St {
    let f = flow_of(s.vel);
    let a = aero_eval(cfg, f.alpha, f.beta, f.ca, f.sa, f.cb, f.sb, s.w, f.v);
    let qs = body.half_rho_s * f.v * f.v;
    // The tether: force (-rearward, 0, down); at r = (0, 0, -arm) its moment r x f is
    // (0, arm rearward, 0).
    let tf = vec3<f32>(-body.tether.x, 0.0, body.tether.y);
    let force = qs * a.c.f + tf;
    let moment = qs * vec3<f32>(cfg.b * a.c.m.x, cfg.cbar * a.c.m.y, cfg.b * a.c.m.z)
        + vec3<f32>(0.0, -body.tether.z * tf.x, 0.0);
    let c = dcm(s.q);
    let g_body = G_FTPS2 * vec3<f32>(c.r0.z, c.r1.z, c.r2.z);
    let dvel = force / body.mass + g_body - cross(s.w, s.vel);
    // I = [[ixx, 0, -ixz], [0, iyy, 0], [-ixz, 0, izz]]
    let h = vec3<f32>(body.ixx * s.w.x - body.ixz * s.w.z, body.iyy * s.w.y, body.izz * s.w.z - body.ixz * s.w.x);
    let rhs = moment - cross(s.w, h);
    let det = body.ixx * body.izz - body.ixz * body.ixz;
    let dw = vec3<f32>(
        (body.izz * rhs.x + body.ixz * rhs.z) / det,
        rhs.y / body.iyy,
        (body.ixz * rhs.x + body.ixx * rhs.z) / det,
    );
    let q = s.q;
    let p = s.w.x;
    let qq = s.w.y;
    let r = s.w.z;
    let dq = 0.5 * vec4<f32>(
        -(p * q.y + qq * q.z + r * q.w),
        p * q.x + r * q.z - qq * q.w,
        qq * q.x - r * q.y + p * q.w,
        r * q.x + qq * q.y - p * q.z,
    );
    // Earth-frame velocity: C^T v.
    let dpos = c.r0 * s.vel.x + c.r1 * s.vel.y + c.r2 * s.vel.z;
    return St(dpos, dvel, dq, dw);
}

fn st_axpy(s: St, h: f32, d: St) -> St {
    return St(s.pos + h * d.pos, s.vel + h * d.vel, s.q + h * d.q, s.w + h * d.w);
}

// Classical RK4 as a loop over its four stages: one copy of the model in the compiled kernel
// instead of four (lavapipe compile time grows fast with kernel size), four loop iterations
// per step (far below lavapipe's per-dispatch loop limit).
fn rk4_step(cfg: Config, body: Body, s: St, dt: f32) -> St {
    var sum = St(vec3<f32>(0.0), vec3<f32>(0.0), vec4<f32>(0.0), vec3<f32>(0.0));
    var stage = s;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let d = derivative(cfg, body, stage);
        // Weights 1, 2, 2, 1; the next stage at t + dt/2, t + dt/2, t + dt.
        sum = st_axpy(sum, select(2.0, 1.0, k == 0u || k == 3u), d);
        stage = st_axpy(s, select(0.5 * dt, dt, k == 2u), d);
    }
    var n = st_axpy(s, dt / 6.0, sum);
    let qn = length(n.q);
    if (qn > 0.0) {
        n.q = n.q / qn;
    }
    return n;
}

// Body rates resolved on the earth vertical: the spin rate, positive to the right.
fn vertical_rate(s: St) -> f32 {
    let c = dcm(s.q);
    return c.r0.z * s.w.x + c.r1.z * s.w.y + c.r2.z * s.w.z;
}

// Table lookup: the twin of src/model/table/ (Axis::locate, GridTable::interpolate_cells), in f32,
// with the cell search unrolled (lavapipe counts loop iterations per dispatch).

struct Cell {
    i: u32,
    f: f32,
}

// Six coefficients: forces (CX, CY, CZ) and moments (Cl, Cm, Cn).
struct C6 {
    f: vec3<f32>,
    m: vec3<f32>,
}

fn bp(a: Axis, i: u32) -> f32 {
    return tables[a.bp_off + i];
}

// The cell of x: the guess for its uniform bucket is within one cell below or two above the
// answer (f32 rounding of the bucket), settled by comparison; edge cells extrapolate.
fn locate(a: Axis, x_in: f32, clamp_on: bool) -> Cell {
    var x = x_in;
    if (clamp_on) {
        x = clamp(x, a.lo, a.hi);
    }
    let k = min(u32(max((x - a.x0) * a.inv_h, 0.0)), a.n_guess - 1u);
    var i = guesses[a.guess_off + k];
    if (i > 0u && x < bp(a, i)) {
        i = i - 1u;
    }
    if (i + 2u < a.n && x >= bp(a, i + 1u)) {
        i = i + 1u;
    }
    if (i + 2u < a.n && x >= bp(a, i + 1u)) {
        i = i + 1u;
    }
    let x0 = bp(a, i);
    return Cell(i, (x - x0) / (bp(a, i + 1u) - x0));
}

// Member j (of m) of the union axis u: its cell for x, with x in union cell uc (from one
// `locate` on u). The member's cell is read from the map after u's guesses; its fraction is
// the member's own, so the result is `locate(member, x, clamp_on)`'s (the twin of
// `AxisUnion::locate`).
fn member_cell(u: Axis, uc: u32, m: u32, j: u32, member: Axis, x_in: f32, clamp_on: bool) -> Cell {
    var x = x_in;
    if (clamp_on) {
        x = clamp(x, member.lo, member.hi);
    }
    let i = guesses[u.guess_off + u.n_guess + uc * m + j];
    let x0 = bp(member, i);
    return Cell(i, (x - x0) / (bp(member, i + 1u) - x0));
}

fn node(t: Table, n: u32) -> C6 {
    let o = t.values_off + 6u * n;
    return C6(
        vec3<f32>(tables[o], tables[o + 1u], tables[o + 2u]),
        vec3<f32>(tables[o + 3u], tables[o + 4u], tables[o + 5u]),
    );
}

fn c6_axpy(acc: C6, w: f32, v: C6) -> C6 {
    return C6(acc.f + w * v.f, acc.m + w * v.m);
}

fn c6_scale(s: f32, v: C6) -> C6 {
    return C6(s * v.f, s * v.m);
}

fn c6_add(a: C6, b: C6) -> C6 {
    return C6(a.f + b.f, a.m + b.m);
}

// The lateral mirror image S = diag(+1, -1, +1, -1, +1, -1).
fn c6_mirror(v: C6) -> C6 {
    return C6(v.f * vec3<f32>(1.0, -1.0, 1.0), v.m * vec3<f32>(-1.0, 1.0, -1.0));
}

fn lookup2(t: Table, c0: Cell, c1: Cell) -> C6 {
    let b = c0.i * t.s0 + c1.i * t.s1;
    var acc = c6_scale((1.0 - c0.f) * (1.0 - c1.f), node(t, b));
    acc = c6_axpy(acc, c0.f * (1.0 - c1.f), node(t, b + t.s0));
    acc = c6_axpy(acc, (1.0 - c0.f) * c1.f, node(t, b + t.s1));
    acc = c6_axpy(acc, c0.f * c1.f, node(t, b + t.s0 + t.s1));
    return acc;
}

fn lookup3(t: Table, c0: Cell, c1: Cell, c2: Cell) -> C6 {
    let b = c0.i * t.s0 + c1.i * t.s1 + c2.i * t.s2;
    let g0 = 1.0 - c0.f;
    let g1 = 1.0 - c1.f;
    let g2 = 1.0 - c2.f;
    var acc = c6_scale(g0 * g1 * g2, node(t, b));
    acc = c6_axpy(acc, c0.f * g1 * g2, node(t, b + t.s0));
    acc = c6_axpy(acc, g0 * c1.f * g2, node(t, b + t.s1));
    acc = c6_axpy(acc, c0.f * c1.f * g2, node(t, b + t.s0 + t.s1));
    acc = c6_axpy(acc, g0 * g1 * c2.f, node(t, b + t.s2));
    acc = c6_axpy(acc, c0.f * g1 * c2.f, node(t, b + t.s0 + t.s2));
    acc = c6_axpy(acc, g0 * c1.f * c2.f, node(t, b + t.s1 + t.s2));
    acc = c6_axpy(acc, c0.f * c1.f * c2.f, node(t, b + t.s0 + t.s1 + t.s2));
    return acc;
}

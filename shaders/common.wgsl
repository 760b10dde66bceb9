// Bindings and layouts shared by every stage. The Rust side that fills these buffers is
// src/gpu/pack.rs; the constants come from the generated prelude (below).

// One table axis: breakpoints at tables[bp_off .. bp_off + n], a uniform-grid index guess at
// guesses[guess_off .. guess_off + n_guess] over x0 + k / inv_h, and the clamp range.
struct Axis {
    bp_off: u32,
    n: u32,
    guess_off: u32,
    n_guess: u32,
    x0: f32,
    inv_h: f32,
    lo: f32,
    hi: f32,
}

// A table of up to three axes, six outputs (CX CY CZ Cl Cm Cn) per node, node-major values at
// tables[values_off + 6 * node]; s0..s2 are the axis strides in nodes.
struct Table {
    a0: Axis,
    a1: Axis,
    a2: Axis,
    values_off: u32,
    s0: u32,
    s1: u32,
    s2: u32,
}

// What one dispatch does (`DispatchDesc` of src/gpu/pack.rs): lanes [0, lanes) each take
// step_count RK4 steps of the runs [0, runs) they hold, taking the next run of the queue as
// one ends.
struct Dispatch {
    lanes: u32,
    runs: u32,
    step_count: u32,
    // This dispatch's busy bits: counters[C_BUSY + slot * busy_words ..], one per workgroup.
    slot: u32,
    // Settle blocks per lane in `blocks`.
    block_cap: u32,
    busy_words: u32,
    pad0: u32,
    pad1: u32,
}

// binding 0: breakpoints and table values, all tables packed (read once, never written).
@group(0) @binding(0) var<storage, read> tables: array<f32>;
// binding 1: cell-search guesses for every axis.
@group(0) @binding(1) var<storage, read> guesses: array<u32>;
// binding 2: one descriptor per table (T_* of the prelude).
@group(0) @binding(2) var<storage, read> descs: array<Table>;
// binding 3: per-run parameters, structure of arrays: params[P_* * runs + run].
@group(0) @binding(3) var<storage, read> params: array<f32>;
// binding 4: per-lane state and statistics, structure of arrays: state[S_* * lanes + lane]
// (for the coefficient kernel: its inputs X_* and outputs Y_*, one lane per point).
@group(0) @binding(4) var<storage, read_write> state: array<f32>;
// binding 5: this dispatch's range.
@group(0) @binding(5) var<uniform> disp: Dispatch;
// binding 6: per-run initial states, init[k * runs + run] (k < INIT_COUNT).
@group(0) @binding(6) var<storage, read> init: array<f32>;
// binding 7: per-run results, results[R_* * runs + run], written once as the run ends.
@group(0) @binding(7) var<storage, read_write> results: array<f32>;
// binding 8: per-lane ring of finished settle blocks, blocks[(slot * B_COUNT + k) * lanes + lane].
@group(0) @binding(8) var<storage, read_write> blocks: array<f32>;
// binding 9: the run queue and its counters (C_NEXT, C_DONE, busy bits from C_BUSY).
@group(0) @binding(9) var<storage, read_write> counters: array<atomic<u32>>;

// The index constants (T_* tables, P_* parameters, F_* option bits, M_* blending methods,
// S_* state and statistics, X_*/Y_* of the coefficient kernel) and the physical constants
// (TAU, DEG, G_FTPS2, MIN_AIRSPEED_FPS, DIVISION_GUARD, EXRR_MIN_ALPHA_DEG) come from the
// prelude that src/gpu/prelude.rs generates from the Rust definitions and puts in front of
// these files. The effects overlay's parameters: factors on the control, forced-oscillation
// and rotary increments (P_K_*); static asymmetry coefficients (P_ASYM: CY, Cl, Cn, each
// c0 c1 c2 in (alpha - 45)/30); a tether (P_TETHER: rearward lb, down lb, arm ft above the CG).

// Parameter k of run `run`.
fn param(k: u32, run: u32) -> f32 {
    return params[k * disp.runs + run];
}

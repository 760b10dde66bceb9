// Bindings, layouts and constants shared by every stage. The Rust side that fills these
// buffers is src/gpu/pack.rs; the index constants there and here are tested to agree.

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

// What one dispatch does: trajectories [0, n), steps step_begin+1 ..= step_begin+step_count.
struct Dispatch {
    n: u32,
    step_begin: u32,
    step_count: u32,
    pad: u32,
}

// binding 0: breakpoints and table values, all tables packed (read once, never written).
@group(0) @binding(0) var<storage, read> tables: array<f32>;
// binding 1: cell-search guesses for every axis.
@group(0) @binding(1) var<storage, read> guesses: array<u32>;
// binding 2: one descriptor per table (T_* below).
@group(0) @binding(2) var<storage, read> descs: array<Table>;
// binding 3: per-trajectory parameters, structure of arrays: params[P_* * n + i].
@group(0) @binding(3) var<storage, read> params: array<f32>;
// binding 4: per-trajectory state and statistics, structure of arrays: state[S_* * n + i]
// (for the coefficient kernel: its inputs X_* and outputs Y_*).
@group(0) @binding(4) var<storage, read_write> state: array<f32>;
// binding 5: this dispatch's range.
@group(0) @binding(5) var<uniform> disp: Dispatch;

// Tables (descs index).
const T_STATIC: u32 = 0u;
const T_ELEVATOR: u32 = 1u;
const T_AILERON: u32 = 2u;
const T_RUDDER: u32 = 3u;
const T_ROLL: u32 = 4u;
const T_PITCH: u32 = 5u;
const T_YAW: u32 = 6u;
const T_ROTARY: u32 = 7u;
const T_ROLL_ZERO: u32 = 8u;
const T_PITCH_ZERO: u32 = 9u;
const T_YAW_ZERO: u32 = 10u;
const T_ROTARY_SYM: u32 = 11u;

// Per-trajectory parameters.
const P_RUDDER: u32 = 0u;
const P_AILERON_LEFT: u32 = 1u;
const P_AILERON_RIGHT: u32 = 2u;
const P_ELEVATOR: u32 = 3u;
const P_METHOD: u32 = 4u;
const P_FLAGS: u32 = 5u;
const P_MASS: u32 = 6u;
const P_IXX: u32 = 7u;
const P_IYY: u32 = 8u;
const P_IZZ: u32 = 9u;
const P_IXZ: u32 = 10u;
const P_HALF_RHO_S: u32 = 11u;
const P_B: u32 = 12u;
const P_CBAR: u32 = 13u;
const P_CG_X: u32 = 14u;
const P_CG_Y: u32 = 15u;
const P_CG_Z: u32 = 16u;
const P_DT: u32 = 17u;
const P_WINDOW_START: u32 = 18u;
const P_TOTAL_STEPS: u32 = 19u;
const P_MAX_SPEED: u32 = 20u;
const P_MAX_RATE: u32 = 21u;
// The effects overlay (src/effects.rs): factors on the control, forced-oscillation and rotary
// increments; static asymmetry coefficients (CY, Cl, Cn, each c0 c1 c2 in (alpha - 45)/30);
// a tether (rearward lb, down lb, arm ft above the CG).
const P_K_AILERON: u32 = 22u;
const P_K_RUDDER: u32 = 23u;
const P_K_ELEVATOR: u32 = 24u;
const P_K_OSC: u32 = 25u;
const P_K_ROTARY: u32 = 26u;
const P_ASYM: u32 = 27u;
const P_TETHER: u32 = 36u;
const P_COUNT: u32 = 39u;

// Option flags (P_FLAGS bits).
const F_NEW_LOOKUP: u32 = 1u;
const F_CLAMP: u32 = 2u;
const F_OSC_THROUGH_ZERO: u32 = 4u;
const F_SYMMETRIC_ROTARY: u32 = 8u;

// Blending methods (P_METHOD).
const M_DIR: u32 = 0u;
const M_HYKAL: u32 = 1u;
const M_KAL2D: u32 = 2u;
const M_EXRR: u32 = 3u;
const M_FOO: u32 = 4u;
const M_RBO: u32 = 5u;

// State and statistics.
const S_POS: u32 = 0u;      // 3
const S_VEL: u32 = 3u;      // 3
const S_QUAT: u32 = 6u;     // 4
const S_OMEGA: u32 = 10u;   // 3
const S_N: u32 = 13u;
const S_ALPHA: u32 = 14u;   // mean, m2
const S_BETA: u32 = 16u;    // mean, m2
const S_RATE: u32 = 18u;    // mean, m2
const S_SPEED: u32 = 20u;   // mean, m2
const S_HEADING: u32 = 22u;
const S_FIRST_T: u32 = 23u;
const S_LAST_T: u32 = 24u;
const S_LAST_VRATE: u32 = 25u;
const S_N_POS: u32 = 26u;
const S_N_NEG: u32 = 27u;
const S_LAST_CROSSING: u32 = 28u;
const S_NEXT_TURN: u32 = 29u;
const S_TURNS: u32 = 30u;   // n, mean, m2
const S_STATUS: u32 = 33u;  // 0 running, 1 non-finite, 2 speed, 3 rate
const S_STOP_STEP: u32 = 34u;
const S_COUNT: u32 = 35u;

// Coefficient kernel inputs and outputs.
const X_ALPHA: u32 = 0u;
const X_BETA: u32 = 1u;
const X_P: u32 = 2u;
const X_Q: u32 = 3u;
const X_R: u32 = 4u;
const X_V: u32 = 5u;
const Y_COEFFS: u32 = 6u;   // 6
const Y_OMEGA_HAT: u32 = 12u;
const Y_OSC_HAT: u32 = 13u; // 3
const Y_CASE: u32 = 16u;
const XY_COUNT: u32 = 17u;

const PI: f32 = 3.14159265358979;
const TAU: f32 = 6.28318530717959;
const DEG: f32 = 57.2957795130823;
const G_FTPS2: f32 = 32.174;
const MIN_AIRSPEED_FPS: f32 = 1.0;
const DIVISION_GUARD: f32 = 1e-9;
const EXRR_MIN_ALPHA_DEG: f32 = 15.0;

fn param(k: u32, i: u32) -> f32 {
    return params[k * disp.n + i];
}

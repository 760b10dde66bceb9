//! Packing for the GPU: the layouts of every buffer (the index constants, written into the
//! WGSL prelude by `prelude.rs`, which the shaders read them from), and the database's tables
//! packed into three storage buffers (values and breakpoints, cell-search guesses,
//! descriptors). Runs are packed into those layouts by `pack_runs.rs`.

use bytemuck::{Pod, Zeroable};

use crate::model::aero::{force_through_zero, symmetrize_rotary};
use crate::model::database::{Database, TermTable};
use crate::model::table::{Axis, GridTable};

/// `Axis` of common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct AxisDesc {
    pub bp_off: u32,
    pub n: u32,
    pub guess_off: u32,
    pub n_guess: u32,
    pub x0: f32,
    pub inv_h: f32,
    pub lo: f32,
    pub hi: f32,
}

/// `Table` of common.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct TableDesc {
    pub axes: [AxisDesc; 3],
    pub values_off: u32,
    pub strides: [u32; 3],
}

/// `Dispatch` of common.wgsl: what one dispatch of the integration kernel does.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct DispatchDesc {
    /// Invocations that hold a lane: [0, lanes).
    pub lanes: u32,
    /// Runs of this call: `params`, `init` and `results` hold [0, runs).
    pub runs: u32,
    /// RK4 steps each lane takes in this dispatch (over as many runs as it finishes).
    pub step_count: u32,
    /// This dispatch's busy workgroups: bits of `counters[C_BUSY + slot * busy_words ..]`.
    pub slot: u32,
    /// Settle blocks kept per lane in `blocks` (the largest `max_blocks` of the call's
    /// settled runs; 1 when none is settled).
    pub block_cap: u32,
    /// Words of busy bits per dispatch: one bit per workgroup.
    pub busy_words: u32,
    pub pad: [u32; 2],
}

/// The tables' descriptors in the order `PackedTables::new` packs them: the kernel's `T_*`
/// index of each (written into the WGSL prelude). The last two are union axes, not tables:
/// their `a0` is one variable's axis over the union of its tables' breakpoints, and after its
/// guesses come, per union cell, each member table's cell on that variable (`UA_*`, `UB_*`), so
/// that one search locates it in every member (the twin of `model::table::AxisUnion`).
pub const TABLES: [&str; 14] = [
    "T_STATIC",
    "T_ELEVATOR",
    // The right aileron's table; the left is its mirror.
    "T_AILERON",
    "T_RUDDER",
    "T_ROLL",
    "T_PITCH",
    "T_YAW",
    "T_ROTARY",
    // The forced-oscillation tables forced through zero at zero rate (--osc-through-zero).
    "T_ROLL_ZERO",
    "T_PITCH_ZERO",
    "T_YAW_ZERO",
    // The rotary table made symmetric (--symmetric-rotary).
    "T_ROTARY_SYM",
    // Alpha over the static, roll, pitch, yaw and rotary tables (members UA_*).
    "T_ALPHA_UNION",
    // Beta over the static and rotary tables (members UB_*).
    "T_BETA_UNION",
];

// The members of the union axes (their order in the cell map after the union's guesses). The
// forced-through-zero and symmetric tables have their originals' axes (checked when packing).
pub const UA_STATIC: usize = 0;
pub const UA_ROLL: usize = 1;
pub const UA_PITCH: usize = 2;
pub const UA_YAW: usize = 3;
pub const UA_ROTARY: usize = 4;
pub const UA_COUNT: usize = 5;
pub const UB_STATIC: usize = 0;
pub const UB_ROTARY: usize = 1;
pub const UB_COUNT: usize = 2;

// Parameters (`params[P_* * n + i]` in the shaders).
pub const P_RUDDER: usize = 0;
pub const P_AILERON_LEFT: usize = 1;
pub const P_AILERON_RIGHT: usize = 2;
pub const P_ELEVATOR: usize = 3;
pub const P_METHOD: usize = 4;
pub const P_FLAGS: usize = 5;
pub const P_MASS: usize = 6;
pub const P_IXX: usize = 7;
pub const P_IYY: usize = 8;
pub const P_IZZ: usize = 9;
pub const P_IXZ: usize = 10;
pub const P_HALF_RHO_S: usize = 11;
pub const P_B: usize = 12;
pub const P_CBAR: usize = 13;
/// The CG offset from the moment reference, ft, body axes.
pub const P_CG_X: usize = 14;
pub const P_CG_Y: usize = 15;
pub const P_CG_Z: usize = 16;
pub const P_DT: usize = 17;
pub const P_WINDOW_START: usize = 18;
pub const P_TOTAL_STEPS: usize = 19;
pub const P_MAX_SPEED: usize = 20;
pub const P_MAX_RATE: usize = 21;
pub const P_K_AILERON: usize = 22;
pub const P_K_RUDDER: usize = 23;
pub const P_K_ELEVATOR: usize = 24;
pub const P_K_OSC: usize = 25;
pub const P_K_ROTARY: usize = 26;
/// Nine: CY c0 c1 c2, Cl c0 c1 c2, Cn c0 c1 c2.
pub const P_ASYM: usize = 27;
/// Three: rearward lb, down lb, arm ft.
pub const P_TETHER: usize = 36;
/// `stop = "settled"`: 1, else 0; then the run's `[settle]` rules (`SettleRules`).
pub const P_SETTLE: usize = 39;
pub const P_SETTLE_START_S: usize = 40;
pub const P_BLOCK_TURNS: usize = 41;
pub const P_BLOCK_S: usize = 42;
pub const P_MIN_BLOCKS: usize = 43;
pub const P_MAX_BLOCKS: usize = 44;
pub const P_SE_MEAN_ALPHA: usize = 45;
pub const P_SE_MEAN_RATE: usize = 46;
pub const P_RECOVERED_S: usize = 47;
/// The mode thresholds the settle rule labels its blocks by (`ModeThresholds`).
pub const P_MIN_TURNS: usize = 48;
pub const P_MIN_SPIN_RATE: usize = 49;
pub const P_MIN_ALPHA: usize = 50;
pub const P_FLAT_ALPHA: usize = 51;
pub const P_MAX_REVERSED: usize = 52;
pub const P_ERRATIC_RMS_ALPHA: usize = 53;
pub const P_STEADY_RMS_ALPHA: usize = 54;
pub const P_STEADY_RMS_BETA: usize = 55;
pub const P_STEADY_RMS_RATE_RATIO: usize = 56;
/// The first pass of a run whose input comes `after_turns`: the turns about the vertical at
/// which the run ends (`END_TURNS`), as `scheduled::step_of_turns` counts them; -1 for any
/// other run.
pub const P_STOP_TURNS: usize = 57;
/// A run with a control schedule (`F_SCHEDULED`) reads these too: the parameters of a call
/// without one end here, and its buffer holds no more (the kernel never reads past them).
pub const P_SCHEDULE: usize = 58;
/// Entries of the schedule (1 to `MAX_GPU_ENTRIES`).
pub const P_SCHED_N: usize = P_SCHEDULE;
/// The recovery criterion (`RecoveryRules`, in steps where it is a time): steps flown after
/// the input (`max_s`), |Omega_v| and |alpha| limits (deg/s, deg), steps held (`hold_s`), and
/// the first sample after the input that the window of what follows counts (`After`).
pub const P_REC_STEPS: usize = P_SCHEDULE + 1;
pub const P_REC_RATE: usize = P_SCHEDULE + 2;
pub const P_REC_ALPHA: usize = P_SCHEDULE + 3;
pub const P_REC_HOLD: usize = P_SCHEDULE + 4;
pub const P_REC_WINDOW: usize = P_SCHEDULE + 5;
/// Entry e of the schedule: `P_ENTRY + e * E_COUNT + E_*`.
pub const P_ENTRY: usize = P_SCHEDULE + 6;
pub const P_COUNT: usize = P_ENTRY + MAX_GPU_ENTRIES * E_COUNT;

/// The most schedule entries the kernel takes; a run with more takes the CPU path. Four:
/// `shaders/recovery.wgsl` keeps the steps they took effect at in one `vec4`.
pub const MAX_GPU_ENTRIES: usize = 4;

// One schedule entry's parameters (`ScheduleEntry`), from its base `P_ENTRY + e * E_COUNT`:
// its trigger (`TRIGGER_*`), its step (`after_s`, as `first_step_at` counts it), its rate
// (deg/s; 0 for a step), the surfaces it moves (bits: 1 rudder, 2 left aileron, 4 right
// aileron, 8 elevator), and its targets for a spin to the right and to the left (rudder, left
// and right aileron, elevator; deg).
pub const E_TRIGGER: usize = 0;
pub const E_STEP: usize = 1;
pub const E_RATE: usize = 2;
pub const E_MOVES: usize = 3;
pub const E_RIGHT: usize = 4;
pub const E_LEFT: usize = 8;
pub const E_COUNT: usize = 12;

// When an entry takes effect (E_TRIGGER): `Trigger` but `AfterTurns`, whose step a first pass
// finds (`P_STOP_TURNS`): the run is then flown as one timed at that step.
pub const TRIGGER_AFTER_S: u32 = 0;
pub const TRIGGER_SETTLED: u32 = 1;
pub const TRIGGER_STOPPED: u32 = 2;

pub const F_NEW_LOOKUP: u32 = 1;
pub const F_CLAMP: u32 = 2;
pub const F_OSC_THROUGH_ZERO: u32 = 4;
pub const F_SYMMETRIC_ROTARY: u32 = 8;
/// The run has a control schedule: it reads `P_SCHEDULE..` and keeps a `REC_*` block.
pub const F_SCHEDULED: u32 = 16;

// One window accumulator (`Acc` of spin.wgsl, `RawAccumulator` here): its components from
// the accumulator's base index.
pub const A_N: usize = 0;
pub const A_ALPHA: usize = 1;
pub const A_BETA: usize = 3;
pub const A_RATE: usize = 5;
pub const A_SPEED: usize = 7;
pub const A_HEADING: usize = 9;
pub const A_FIRST_T: usize = 10;
/// Negative while the accumulator has no sample (nor one it continues from).
pub const A_LAST_T: usize = 11;
pub const A_LAST_VRATE: usize = 12;
pub const A_N_POS: usize = 13;
pub const A_N_NEG: usize = 14;
pub const A_LAST_CROSSING: usize = 15;
pub const A_NEXT_TURN: usize = 16;
pub const A_TURNS: usize = 17;
pub const A_COUNT: usize = 20;

// A lane's state (`state[S_* * lanes + lane]` in the shaders): the run it holds, its 13-state
// vector, its window and the settle rule's accumulators.
pub const S_POS: usize = 0;
pub const S_VEL: usize = 3;
pub const S_QUAT: usize = 6;
pub const S_OMEGA: usize = 10;
/// The window's accumulator (A_COUNT components).
pub const S_ACC: usize = 13;
/// The settle rule's block being filled (A_COUNT components).
pub const S_BLOCK: usize = S_ACC + A_COUNT;
/// The settle rule's stretch below the stall threshold (A_COUNT components).
pub const S_BELOW: usize = S_BLOCK + A_COUNT;
/// The run the lane holds, plus one (0: none yet, so a zeroed buffer is a set of empty lanes
/// that take their first runs; -1: retired, the queue was empty).
pub const S_RUN: usize = S_BELOW + A_COUNT;
/// Steps the lane's run has taken.
pub const S_STEP: usize = S_RUN + 1;
/// Whether the block and the stretch below the stall threshold have begun (1 or 0).
pub const S_BLOCK_ON: usize = S_RUN + 2;
pub const S_BELOW_ON: usize = S_RUN + 3;
/// Blocks the run has finished (the ring `blocks` holds the latest `max_blocks`).
pub const S_BLOCKS_DONE: usize = S_RUN + 4;
/// The first pass of an `after_turns` run: the integral of the vertical rate since the start
/// (rad), and the rate at the latest step (rad/s).
pub const S_TURN_INT: usize = S_RUN + 5;
pub const S_TURN_LAST: usize = S_RUN + 6;
/// A scheduled run's recovery bookkeeping (REC_COUNT components).
pub const S_REC: usize = S_RUN + 7;
pub const S_COUNT: usize = S_REC + REC_COUNT;

// A scheduled run's recovery bookkeeping (`Rec` of recovery.wgsl), the same in a lane's
// state (from S_REC) and in its result (from R_REC): the input's step (-1 before it), the
// spin's sense (+1 right, -1 left), the next entry to apply, whether the airplane has rotated
// since the latest entry; each surface's actuator (`schedule::Actuator`: its start step, from,
// to, rate deg/s with 0 a step; rudder, left and right aileron, elevator); and the recovery
// criterion's track (`recovery::RecoveryTrack`): samples, the latest signed Omega_v, its
// integral (deg), the altitude at the input and now (ft), where the criterion began to hold
// (sample -1 none, integral, altitude) and where it had held for hold_s (the same), samples
// off the tables, the window of what follows (samples, sums of rate and alpha, largest
// |alpha|); and the step each entry took effect at (-1 not).
pub const REC_K_IN: usize = 0;
pub const REC_SENSE: usize = 1;
pub const REC_NEXT: usize = 2;
pub const REC_ROTATED: usize = 3;
pub const REC_ACT_K0: usize = 4;
pub const REC_ACT_FROM: usize = 8;
pub const REC_ACT_TO: usize = 12;
pub const REC_ACT_RATE: usize = 16;
pub const REC_N: usize = 20;
pub const REC_LAST_RATE: usize = 21;
pub const REC_INTEGRAL: usize = 22;
pub const REC_Z_IN: usize = 23;
pub const REC_Z: usize = 24;
pub const REC_CAND: usize = 25;
pub const REC_DONE: usize = 28;
pub const REC_EXTRAP: usize = 31;
pub const REC_WIN: usize = 32;
pub const REC_APPLIED: usize = 36;
pub const REC_COUNT: usize = REC_APPLIED + MAX_GPU_ENTRIES;

// A run's initial state (`init[k * runs + run]`, k < INIT_COUNT): `State::to_array`.
pub const INIT_COUNT: usize = 13;

// A run's result (`results[R_* * runs + run]`): how it ended, its steps, the accumulator its
// characteristics come from (the window's, or the settled stretch's) and its final state.
pub const R_STATUS: usize = 0;
pub const R_STEPS: usize = 1;
pub const R_ACC: usize = 2;
pub const R_STATE: usize = R_ACC + A_COUNT;
/// A scheduled run's recovery bookkeeping at its end (REC_COUNT components): the results of a
/// call without a scheduled run end here, and its buffer holds no more.
pub const R_REC: usize = R_STATE + INIT_COUNT;
pub const R_COUNT: usize = R_REC + REC_COUNT;

// How a run ended (R_STATUS).
pub const END_DURATION: u32 = 0;
pub const END_NON_FINITE: u32 = 1;
pub const END_SPEED: u32 = 2;
pub const END_RATE: u32 = 3;
pub const END_SETTLED: u32 = 4;
/// The first pass of an `after_turns` run reached its turns (`P_STOP_TURNS`).
pub const END_TURNS: u32 = 5;

// One finished settle block (`blocks[(slot * B_COUNT + k) * lanes + lane]`): its mean alpha
// and mean Omega b/2V, its label (mode * 3 + direction, where direction is 0 none, 1 left,
// 2 right; -1 where it is no spin), and its accumulator (A_COUNT components).
pub const B_MEAN_ALPHA: usize = 0;
pub const B_MEAN_RATE: usize = 1;
pub const B_LABEL: usize = 2;
pub const B_ACC: usize = 3;
pub const B_COUNT: usize = B_ACC + A_COUNT;

// The counters (`counters[C_*]`, atomic u32): the next run a lane takes, runs finished, and
// per dispatch of a chunk one bit per workgroup, set by any of its lanes that had a run.
pub const C_NEXT: usize = 0;
pub const C_DONE: usize = 1;
pub const C_BUSY: usize = 2;

// Coefficient kernel (its inputs X_* and outputs Y_* in `state`).
pub const X_ALPHA: usize = 0;
pub const X_BETA: usize = 1;
pub const X_P: usize = 2;
pub const X_Q: usize = 3;
pub const X_R: usize = 4;
pub const X_V: usize = 5;
pub const Y_COEFFS: usize = 6;
pub const Y_OMEGA_HAT: usize = 12;
pub const Y_OSC_HAT: usize = 13;
pub const Y_CASE: usize = 16;
pub const XY_COUNT: usize = 17;

/// Every index constant above as (WGSL name, value), written into the WGSL prelude.
pub const INDEX_CONSTANTS: &[(&str, usize)] = &[
    ("UA_STATIC", UA_STATIC),
    ("UA_ROLL", UA_ROLL),
    ("UA_PITCH", UA_PITCH),
    ("UA_YAW", UA_YAW),
    ("UA_ROTARY", UA_ROTARY),
    ("UA_COUNT", UA_COUNT),
    ("UB_STATIC", UB_STATIC),
    ("UB_ROTARY", UB_ROTARY),
    ("UB_COUNT", UB_COUNT),
    ("P_RUDDER", P_RUDDER),
    ("P_AILERON_LEFT", P_AILERON_LEFT),
    ("P_AILERON_RIGHT", P_AILERON_RIGHT),
    ("P_ELEVATOR", P_ELEVATOR),
    ("P_METHOD", P_METHOD),
    ("P_FLAGS", P_FLAGS),
    ("P_MASS", P_MASS),
    ("P_IXX", P_IXX),
    ("P_IYY", P_IYY),
    ("P_IZZ", P_IZZ),
    ("P_IXZ", P_IXZ),
    ("P_HALF_RHO_S", P_HALF_RHO_S),
    ("P_B", P_B),
    ("P_CBAR", P_CBAR),
    ("P_CG_X", P_CG_X),
    ("P_CG_Y", P_CG_Y),
    ("P_CG_Z", P_CG_Z),
    ("P_DT", P_DT),
    ("P_WINDOW_START", P_WINDOW_START),
    ("P_TOTAL_STEPS", P_TOTAL_STEPS),
    ("P_MAX_SPEED", P_MAX_SPEED),
    ("P_MAX_RATE", P_MAX_RATE),
    ("P_K_AILERON", P_K_AILERON),
    ("P_K_RUDDER", P_K_RUDDER),
    ("P_K_ELEVATOR", P_K_ELEVATOR),
    ("P_K_OSC", P_K_OSC),
    ("P_K_ROTARY", P_K_ROTARY),
    ("P_ASYM", P_ASYM),
    ("P_TETHER", P_TETHER),
    ("P_SETTLE", P_SETTLE),
    ("P_SETTLE_START_S", P_SETTLE_START_S),
    ("P_BLOCK_TURNS", P_BLOCK_TURNS),
    ("P_BLOCK_S", P_BLOCK_S),
    ("P_MIN_BLOCKS", P_MIN_BLOCKS),
    ("P_MAX_BLOCKS", P_MAX_BLOCKS),
    ("P_SE_MEAN_ALPHA", P_SE_MEAN_ALPHA),
    ("P_SE_MEAN_RATE", P_SE_MEAN_RATE),
    ("P_RECOVERED_S", P_RECOVERED_S),
    ("P_MIN_TURNS", P_MIN_TURNS),
    ("P_MIN_SPIN_RATE", P_MIN_SPIN_RATE),
    ("P_MIN_ALPHA", P_MIN_ALPHA),
    ("P_FLAT_ALPHA", P_FLAT_ALPHA),
    ("P_MAX_REVERSED", P_MAX_REVERSED),
    ("P_ERRATIC_RMS_ALPHA", P_ERRATIC_RMS_ALPHA),
    ("P_STEADY_RMS_ALPHA", P_STEADY_RMS_ALPHA),
    ("P_STEADY_RMS_BETA", P_STEADY_RMS_BETA),
    ("P_STEADY_RMS_RATE_RATIO", P_STEADY_RMS_RATE_RATIO),
    ("P_STOP_TURNS", P_STOP_TURNS),
    ("P_SCHED_N", P_SCHED_N),
    ("P_REC_STEPS", P_REC_STEPS),
    ("P_REC_RATE", P_REC_RATE),
    ("P_REC_ALPHA", P_REC_ALPHA),
    ("P_REC_HOLD", P_REC_HOLD),
    ("P_REC_WINDOW", P_REC_WINDOW),
    ("P_ENTRY", P_ENTRY),
    ("P_COUNT", P_COUNT),
    ("MAX_GPU_ENTRIES", MAX_GPU_ENTRIES),
    ("E_TRIGGER", E_TRIGGER),
    ("E_STEP", E_STEP),
    ("E_RATE", E_RATE),
    ("E_MOVES", E_MOVES),
    ("E_RIGHT", E_RIGHT),
    ("E_LEFT", E_LEFT),
    ("E_COUNT", E_COUNT),
    ("TRIGGER_AFTER_S", TRIGGER_AFTER_S as usize),
    ("TRIGGER_SETTLED", TRIGGER_SETTLED as usize),
    ("TRIGGER_STOPPED", TRIGGER_STOPPED as usize),
    ("F_NEW_LOOKUP", F_NEW_LOOKUP as usize),
    ("F_CLAMP", F_CLAMP as usize),
    ("F_OSC_THROUGH_ZERO", F_OSC_THROUGH_ZERO as usize),
    ("F_SYMMETRIC_ROTARY", F_SYMMETRIC_ROTARY as usize),
    ("F_SCHEDULED", F_SCHEDULED as usize),
    ("A_N", A_N),
    ("A_ALPHA", A_ALPHA),
    ("A_BETA", A_BETA),
    ("A_RATE", A_RATE),
    ("A_SPEED", A_SPEED),
    ("A_HEADING", A_HEADING),
    ("A_FIRST_T", A_FIRST_T),
    ("A_LAST_T", A_LAST_T),
    ("A_LAST_VRATE", A_LAST_VRATE),
    ("A_N_POS", A_N_POS),
    ("A_N_NEG", A_N_NEG),
    ("A_LAST_CROSSING", A_LAST_CROSSING),
    ("A_NEXT_TURN", A_NEXT_TURN),
    ("A_TURNS", A_TURNS),
    ("A_COUNT", A_COUNT),
    ("S_POS", S_POS),
    ("S_VEL", S_VEL),
    ("S_QUAT", S_QUAT),
    ("S_OMEGA", S_OMEGA),
    ("S_ACC", S_ACC),
    ("S_BLOCK", S_BLOCK),
    ("S_BELOW", S_BELOW),
    ("S_RUN", S_RUN),
    ("S_STEP", S_STEP),
    ("S_BLOCK_ON", S_BLOCK_ON),
    ("S_BELOW_ON", S_BELOW_ON),
    ("S_BLOCKS_DONE", S_BLOCKS_DONE),
    ("S_TURN_INT", S_TURN_INT),
    ("S_TURN_LAST", S_TURN_LAST),
    ("S_REC", S_REC),
    ("S_COUNT", S_COUNT),
    ("REC_K_IN", REC_K_IN),
    ("REC_SENSE", REC_SENSE),
    ("REC_NEXT", REC_NEXT),
    ("REC_ROTATED", REC_ROTATED),
    ("REC_ACT_K0", REC_ACT_K0),
    ("REC_ACT_FROM", REC_ACT_FROM),
    ("REC_ACT_TO", REC_ACT_TO),
    ("REC_ACT_RATE", REC_ACT_RATE),
    ("REC_N", REC_N),
    ("REC_LAST_RATE", REC_LAST_RATE),
    ("REC_INTEGRAL", REC_INTEGRAL),
    ("REC_Z_IN", REC_Z_IN),
    ("REC_Z", REC_Z),
    ("REC_CAND", REC_CAND),
    ("REC_DONE", REC_DONE),
    ("REC_EXTRAP", REC_EXTRAP),
    ("REC_WIN", REC_WIN),
    ("REC_APPLIED", REC_APPLIED),
    ("REC_COUNT", REC_COUNT),
    ("INIT_COUNT", INIT_COUNT),
    ("R_STATUS", R_STATUS),
    ("R_STEPS", R_STEPS),
    ("R_ACC", R_ACC),
    ("R_STATE", R_STATE),
    ("R_REC", R_REC),
    ("R_COUNT", R_COUNT),
    ("B_MEAN_ALPHA", B_MEAN_ALPHA),
    ("B_MEAN_RATE", B_MEAN_RATE),
    ("B_LABEL", B_LABEL),
    ("B_ACC", B_ACC),
    ("B_COUNT", B_COUNT),
    ("C_NEXT", C_NEXT),
    ("C_DONE", C_DONE),
    ("C_BUSY", C_BUSY),
    ("END_DURATION", END_DURATION as usize),
    ("END_NON_FINITE", END_NON_FINITE as usize),
    ("END_SPEED", END_SPEED as usize),
    ("END_RATE", END_RATE as usize),
    ("END_SETTLED", END_SETTLED as usize),
    ("END_TURNS", END_TURNS as usize),
    ("X_ALPHA", X_ALPHA),
    ("X_BETA", X_BETA),
    ("X_P", X_P),
    ("X_Q", X_Q),
    ("X_R", X_R),
    ("X_V", X_V),
    ("Y_COEFFS", Y_COEFFS),
    ("Y_OMEGA_HAT", Y_OMEGA_HAT),
    ("Y_OSC_HAT", Y_OSC_HAT),
    ("Y_CASE", Y_CASE),
    ("XY_COUNT", XY_COUNT),
];

/// The database as the three table buffers.
#[derive(Debug, Clone)]
pub struct PackedTables {
    pub values: Vec<f32>,
    pub guesses: Vec<u32>,
    pub descs: Vec<TableDesc>,
}

/// Largest cell-search guess table per axis.
const MAX_GUESSES: usize = 1 << 16;

impl PackedTables {
    /// Packs every table the kernel reads, widened to six outputs. Fails (with the reason) when
    /// the database does not fit the kernel's assumptions, so the caller can use the CPU path.
    pub fn new(db: &Database) -> Result<PackedTables, String> {
        let grid = &db.static_.table.axes;
        for t in [&db.elevator, &db.aileron_right, &db.rudder] {
            if t.table.axes[0] != grid[0] || t.table.axes[1] != grid[1] {
                return Err(format!(
                    "the GPU kernel needs the control tables on the static table's alpha/beta \
                     grid; `{}` has another",
                    t.table.name
                ));
            }
        }
        let zero = |t: &TermTable| {
            let mut table = t.table.clone();
            force_through_zero(&mut table);
            TermTable::new(table, t.slots.clone())
        };
        let mut sym = db.rotary.clone();
        symmetrize_rotary(&mut sym, &db.aileron_left.signs);
        let sym = TermTable::new(sym.table, sym.slots);
        let tables: [TermTable; 12] = [
            db.static_.clone(),
            db.elevator.clone(),
            db.aileron_right.clone(),
            db.rudder.clone(),
            db.roll_osc.clone(),
            db.pitch_osc.clone(),
            db.yaw_osc.clone(),
            db.rotary.clone(),
            zero(&db.roll_osc),
            zero(&db.pitch_osc),
            zero(&db.yaw_osc),
            sym,
        ];
        let mut p = PackedTables {
            values: Vec::new(),
            guesses: Vec::new(),
            descs: Vec::new(),
        };
        for t in &tables {
            let desc = p.push_table(&t.wide)?;
            p.descs.push(desc);
        }
        // The variants must read the cells their originals' members are located in.
        for (a, b) in [(4, 8), (5, 9), (6, 10), (7, 11)] {
            if tables[a].wide.axes != tables[b].wide.axes {
                return Err(format!(
                    "table `{}` and its variant have different axes",
                    tables[a].wide.name
                ));
            }
        }
        let alpha: Vec<&[f64]> = [0, 4, 5, 6, 7]
            .iter()
            .map(|&t| tables[t].wide.axes[0].breakpoints.as_slice())
            .collect();
        let beta: Vec<&[f64]> = vec![
            &tables[0].wide.axes[1].breakpoints,
            &tables[7].wide.axes[2].breakpoints,
        ];
        for (name, members) in [("alpha", alpha), ("beta", beta)] {
            let desc = p.push_union(name, &members)?;
            p.descs.push(desc);
        }
        Ok(p)
    }

    /// One search axis over the union of `members`' breakpoints (in f32, as the tables hold
    /// them), and after its guesses each member's cell per union cell: the count of the
    /// member's interior breakpoints at or below the union cell's start, the cell the member's
    /// own search finds anywhere in that union cell.
    fn push_union(&mut self, name: &str, members: &[&[f64]]) -> Result<TableDesc, String> {
        let f32s = |bp: &[f64]| bp.iter().map(|&b| b as f32).collect::<Vec<f32>>();
        let mut all: Vec<f32> = members.iter().flat_map(|bp| f32s(bp)).collect();
        all.sort_by(f32::total_cmp);
        all.dedup();
        let union =
            Axis::new(name, all.iter().map(|&b| b as f64).collect()).map_err(|e| e.to_string())?;
        let mut desc = TableDesc::zeroed();
        desc.axes[0] = self.push_axis(&format!("{name} union"), &union)?;
        let members: Vec<Vec<f32>> = members.iter().map(|bp| f32s(bp)).collect();
        for &start in &all[..all.len() - 1] {
            for bp in &members {
                let cell = bp[1..bp.len() - 1].partition_point(|&b| b <= start);
                self.guesses.push(cell as u32);
            }
        }
        Ok(desc)
    }

    fn push_table(&mut self, t: &GridTable) -> Result<TableDesc, String> {
        if t.ndim() > 3 {
            return Err(format!("table `{}` has more than three axes", t.name));
        }
        let mut desc = TableDesc::zeroed();
        for d in 0..t.axes.len() {
            desc.axes[d] = self.push_axis(&t.name, &t.axes[d])?;
            desc.strides[d] = t.strides()[d] as u32;
        }
        desc.values_off = self.values.len() as u32;
        self.values.extend(t.values.iter().map(|&v| v as f32));
        Ok(desc)
    }

    /// Axis `d` of `t`: its breakpoints (f32) and its uniform-bucket guesses.
    fn push_axis(&mut self, table: &str, axis: &Axis) -> Result<AxisDesc, String> {
        let bp: Vec<f32> = axis.breakpoints.iter().map(|&b| b as f32).collect();
        let min_gap = bp
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f32::INFINITY, f32::min);
        if min_gap.is_nan() || min_gap <= 0.0 {
            return Err(format!(
                "table `{table}` axis `{}`: breakpoints collide in f32",
                axis.name
            ));
        }
        let range = bp[bp.len() - 1] - bp[0];
        let n_guess = (range / min_gap).ceil() as usize + 1;
        if n_guess > MAX_GUESSES {
            return Err(format!(
                "table `{table}` axis `{}`: breakpoints too unevenly spaced for the GPU search",
                axis.name
            ));
        }
        let guess_off = self.guesses.len();
        for k in 0..n_guess {
            let x = bp[0] + k as f32 * min_gap;
            // Cells as the CPU search finds them: interior breakpoints <= x.
            let cell = bp[1..bp.len() - 1].partition_point(|&b| b <= x);
            self.guesses.push(cell as u32);
        }
        let desc = AxisDesc {
            bp_off: self.values.len() as u32,
            n: bp.len() as u32,
            guess_off: guess_off as u32,
            n_guess: n_guess as u32,
            x0: bp[0],
            inv_h: 1.0 / min_gap,
            lo: bp[0],
            hi: bp[bp.len() - 1],
        };
        self.values.extend_from_slice(&bp);
        Ok(desc)
    }
}

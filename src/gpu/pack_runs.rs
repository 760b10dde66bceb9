//! Runs packed for the GPU in the layouts of `pack.rs`: structure-of-arrays parameter and
//! state buffers (a scheduled run's control segments with them), and the results read back
//! out of them.

use super::pack::*;
use crate::sim::dynamics::State;
use crate::sim::run::RunSpec;
use crate::sim::schedule::{FullDeflections, Trigger, first_step_at};
use crate::sim::settle::Stop;
use crate::sim::spin::RawAccumulator;

/// The method index the kernel switches on (`M_*` in the WGSL prelude): its place in
/// `Method::ALL`.
pub fn method_index(m: crate::model::blending::Method) -> u32 {
    crate::model::blending::Method::ALL
        .iter()
        .position(|x| *x == m)
        .expect("every method is in Method::ALL") as u32
}

/// The parameters per run of a call of `specs`: `P_COUNT` where any has a control schedule,
/// else `P_SCHEDULE` (the schedule's parameters are read only by a scheduled run).
pub fn param_count(specs: &[RunSpec]) -> usize {
    if specs.iter().any(|s| !s.schedule.is_empty()) {
        P_COUNT
    } else {
        P_SCHEDULE
    }
}

/// Structure-of-arrays parameters of `specs`: `out[k * n + i]` is parameter k of run i, for
/// k below [`param_count`]. `full` is what a named recovery input's "full" is (the tables').
/// A scheduled run is packed as its spin up to the input (`scheduled::spin_phase`: clipped at
/// an `after_s` input, flown settled for `on = "settled"`), with its schedule after it; it
/// must be one the kernel takes ([`gpu_schedule_refusal`] is `None`). A run whose input comes
/// `after_turns` is packed as its first pass: the run without its schedule, ending where the
/// turns come up (`END_TURNS`); `GpuContext::simulate` then flies it timed at that step.
pub fn pack_params(specs: &[RunSpec], moment_ref_pct: f64, full: &FullDeflections) -> Vec<f32> {
    let n = specs.len();
    let mut out = vec![0.0f32; param_count(specs) * n];
    for (i, spec) in specs.iter().enumerate() {
        let mut set = |k: usize, v: f64| out[k * n + i] = v as f32;
        let spin = flown_scheduled(spec);
        let s = spin.as_ref().unwrap_or(spec);
        // The airframe the dynamics see (the effects' Ixz where it sets one).
        let a = &s.effective_airframe();
        set(P_RUDDER, s.controls.rudder);
        set(P_AILERON_LEFT, s.controls.aileron_left);
        set(P_AILERON_RIGHT, s.controls.aileron_right);
        set(P_ELEVATOR, s.controls.elevator);
        set(P_METHOD, method_index(s.aero.method) as f64);
        let o = &s.aero;
        let flag = |on: bool, bit: u32| if on { bit } else { 0 };
        let flags = flag(o.new_lookup, F_NEW_LOOKUP)
            | flag(o.clamp, F_CLAMP)
            | flag(o.osc_through_zero, F_OSC_THROUGH_ZERO)
            | flag(o.symmetric_rotary, F_SYMMETRIC_ROTARY)
            | flag(spin.is_some(), F_SCHEDULED);
        set(P_FLAGS, flags as f64);
        set(P_MASS, a.mass.mass_slug());
        set(P_IXX, a.mass.ixx);
        set(P_IYY, a.mass.iyy);
        set(P_IZZ, a.mass.izz);
        set(P_IXZ, a.mass.ixz);
        set(P_HALF_RHO_S, 0.5 * s.rho_slug_ft3 * a.geometry.s_ft2);
        set(P_B, a.geometry.b_ft);
        set(P_CBAR, a.geometry.cbar_ft);
        let d = a.cg.offset_ft(moment_ref_pct, a.geometry.cbar_ft);
        for (k, v) in [P_CG_X, P_CG_Y, P_CG_Z].into_iter().zip(d) {
            set(k, v);
        }
        set(P_DT, s.dt_s);
        set(P_WINDOW_START, window_start_step(s) as f64);
        set(P_TOTAL_STEPS, s.steps() as f64);
        set(P_MAX_SPEED, s.thresholds.max_speed_fps);
        set(P_MAX_RATE, s.thresholds.max_rate_rad_s);
        let e = &s.effects;
        let k = e.control_scales();
        set(P_K_AILERON, k.aileron);
        set(P_K_RUDDER, k.rudder);
        set(P_K_ELEVATOR, k.elevator);
        set(P_K_OSC, e.rate_damping.unwrap_or(1.0));
        set(P_K_ROTARY, e.rotary_scale.unwrap_or(1.0));
        let asym = e.static_asymmetry.unwrap_or_default();
        for (j, c) in [asym.cy, asym.cl, asym.cn].iter().flatten().enumerate() {
            set(P_ASYM + j, *c);
        }
        if let Some(t) = &e.tether {
            set(P_TETHER, t.rearward_lb);
            set(P_TETHER + 1, t.down_lb);
            set(P_TETHER + 2, t.arm_ft);
        }
        let r = &s.settle;
        set(P_SETTLE, f64::from(u8::from(s.stop == Stop::Settled)));
        set(P_SETTLE_START_S, r.start_s);
        set(P_BLOCK_TURNS, r.block_turns.into());
        set(P_BLOCK_S, r.block_s);
        set(P_MIN_BLOCKS, r.min_blocks.into());
        set(P_MAX_BLOCKS, r.max_blocks.into());
        set(P_SE_MEAN_ALPHA, r.se_mean_alpha_deg);
        set(P_SE_MEAN_RATE, r.se_mean_spin_rate_hat);
        set(P_RECOVERED_S, r.recovered_s);
        let th = &s.thresholds;
        set(P_MIN_TURNS, th.min_turns);
        set(P_MIN_SPIN_RATE, th.min_spin_rate_hat);
        set(P_MIN_ALPHA, th.min_alpha_deg);
        set(P_FLAT_ALPHA, th.flat_alpha_deg);
        set(P_MAX_REVERSED, th.max_reversed_fraction);
        set(P_ERRATIC_RMS_ALPHA, th.erratic_rms_alpha_deg);
        set(P_STEADY_RMS_ALPHA, th.steady_rms_alpha_deg);
        set(P_STEADY_RMS_BETA, th.steady_rms_beta_deg);
        set(P_STEADY_RMS_RATE_RATIO, th.steady_rms_spin_rate_ratio);
        let turns = match spec.schedule.entries.first().map(|e| e.trigger) {
            Some(Trigger::AfterTurns(n)) => n,
            _ => -1.0,
        };
        set(P_STOP_TURNS, turns);
        if spin.is_some() {
            pack_schedule(&mut set, spec, full);
        }
    }
    out
}

/// Why the kernel does not take `spec`'s schedule, if it does not: more entries than
/// `MAX_GPU_ENTRIES`.
pub fn gpu_schedule_refusal(spec: &RunSpec) -> Option<String> {
    let entries = &spec.schedule.entries;
    (entries.len() > MAX_GPU_ENTRIES).then(|| {
        format!(
            "a schedule of {} entries (the GPU kernel takes {MAX_GPU_ENTRIES})",
            entries.len()
        )
    })
}

/// A scheduled run's schedule and recovery criterion (`P_SCHED_N..`).
fn pack_schedule(set: &mut impl FnMut(usize, f64), spec: &RunSpec, full: &FullDeflections) {
    let dt = spec.dt_s;
    let step = |t: f64| first_step_at(t, dt) as f64;
    let r = &spec.recovery;
    set(P_SCHED_N, spec.schedule.entries.len() as f64);
    set(P_REC_STEPS, step(r.max_s));
    set(P_REC_RATE, r.rate_deg_s);
    set(P_REC_ALPHA, r.alpha_deg);
    set(P_REC_HOLD, step(r.hold_s));
    set(
        P_REC_WINDOW,
        crate::sim::recovery::window_from_sample(r, dt) as f64,
    );
    for (e, entry) in spec.schedule.entries.iter().enumerate() {
        let base = P_ENTRY + e * E_COUNT;
        let (trigger, at) = match entry.trigger {
            Trigger::AfterS(t) => (TRIGGER_AFTER_S, step(t)),
            Trigger::Settled => (TRIGGER_SETTLED, 0.0),
            Trigger::Stopped => (TRIGGER_STOPPED, 0.0),
            Trigger::AfterTurns(_) => unreachable!("packed as its first pass"),
        };
        set(base + E_TRIGGER, trigger.into());
        set(base + E_STEP, at);
        set(base + E_RATE, entry.rate_deg_s.unwrap_or(0.0));
        let moves = entry
            .moves()
            .iter()
            .enumerate()
            .fold(0u32, |m, (j, on)| m | (u32::from(*on) << j));
        set(base + E_MOVES, moves.into());
        // The targets of the surfaces it moves do not depend on the controls it changes.
        for (off, right) in [(E_RIGHT, true), (E_LEFT, false)] {
            let c = entry.target(spec.controls, right, full);
            let c = [c.rudder, c.aileron_left, c.aileron_right, c.elevator];
            for (j, v) in c.into_iter().enumerate() {
                set(base + off + j, v);
            }
        }
    }
}

/// The settle blocks each lane keeps for these runs: the largest `max_blocks` of the settled
/// ones (1 where none is settled, so that the buffer is never empty).
pub fn block_capacity(specs: &[RunSpec]) -> u32 {
    specs
        .iter()
        .filter(|s| settles(s))
        .map(|s| s.settle.max_blocks)
        .max()
        .unwrap_or(1)
        .max(1)
}

/// The spin phase of a run the kernel flies with its schedule (`F_SCHEDULED`): `None` for a
/// run without one, and for the first pass of an `after_turns` run, which is flown plain.
pub fn flown_scheduled(spec: &RunSpec) -> Option<RunSpec> {
    crate::sim::scheduled::spin_phase(spec).map(|(spin, _)| spin)
}

/// Whether the kernel runs the settle rule on `spec`: `stop = "settled"`, or a scheduled run
/// whose input comes once it settles (its spin phase is flown settled).
pub fn settles(spec: &RunSpec) -> bool {
    match crate::sim::scheduled::spin_phase(spec) {
        Some((spin, _)) => spin.stop == Stop::Settled,
        None => spec.stop == Stop::Settled,
    }
}

/// The steps the kernel may take of `spec`: its own, or for a scheduled run its spin up to
/// the input (at most its own) and `[recovery] max_s` after it.
pub fn kernel_steps(spec: &RunSpec) -> usize {
    if spec.schedule.is_empty() {
        spec.steps()
    } else {
        spec.steps()
            .saturating_add(first_step_at(spec.recovery.max_s, spec.dt_s))
    }
}

/// First step whose sample enters the statistics (as in `sim::simulate`).
pub fn window_start_step(s: &RunSpec) -> usize {
    ((s.duration_s - s.window_s).max(0.0) / s.dt_s).round() as usize
}

/// Structure-of-arrays initial states, `out[k * n + i]` (k < INIT_COUNT); the kernel begins
/// each run's statistics itself when a lane takes it.
pub fn pack_initial_states(specs: &[RunSpec]) -> Vec<f32> {
    let n = specs.len();
    let mut out = vec![0.0f32; INIT_COUNT * n];
    for (i, s) in specs.iter().enumerate() {
        // A start not solved for is NaN: the run ends at once as non-finite (the backend
        // keeps such runs off the device, `execution::Simulator`).
        let st = s.initial.state().map_or([f64::NAN; 13], |s| s.to_array());
        for (k, v) in st.iter().enumerate() {
            out[k * n + i] = *v as f32;
        }
    }
    out
}

/// The accumulator at `base` of run i in a structure-of-arrays buffer of n runs.
pub fn raw_accumulator(buf: &[f32], n: usize, i: usize, base: usize) -> RawAccumulator {
    let g = |k: usize| column(buf, n, i, base + k);
    RawAccumulator {
        n: g(A_N),
        alpha: (g(A_ALPHA), g(A_ALPHA + 1)),
        beta: (g(A_BETA), g(A_BETA + 1)),
        rate: (g(A_RATE), g(A_RATE + 1)),
        speed: (g(A_SPEED), g(A_SPEED + 1)),
        heading: g(A_HEADING),
        first_t: g(A_FIRST_T),
        last_t: g(A_LAST_T),
        last_vertical_rate: g(A_LAST_VRATE),
        n_pos: g(A_N_POS),
        n_neg: g(A_N_NEG),
        last_crossing: g(A_LAST_CROSSING),
        next_turn: g(A_NEXT_TURN),
        turns: (g(A_TURNS), g(A_TURNS + 1), g(A_TURNS + 2)),
    }
}

/// Run i's values out of a structure-of-arrays buffer of `count` components.
pub fn column(buf: &[f32], n: usize, i: usize, k: usize) -> f64 {
    buf[k * n + i] as f64
}

/// The 13-state vector at `base` of run i in a structure-of-arrays buffer of n runs.
pub fn state_of(buf: &[f32], n: usize, i: usize, base: usize) -> State {
    let g = |k: usize| column(buf, n, i, base + k);
    State {
        pos: [g(0), g(1), g(2)],
        vel: [g(3), g(4), g(5)],
        quat: [g(6), g(7), g(8), g(9)],
        omega: [g(10), g(11), g(12)],
    }
}

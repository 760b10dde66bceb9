//! A run with a control schedule: its spin up to the recovery input on the scalar path, then
//! `[recovery] max_s` more with the schedule's controls, measured by `sim::recovery`.

use crate::error::Result;
use crate::model::controls::Controls;
use crate::model::database::Database;
use crate::sim::dynamics::{AeroLoads, RigidBody, State, rk4_step};
use crate::sim::recovery::RecoveryTrack;
use crate::sim::run::{HistoryRow, RunResult, RunSpec, divergence, simulate_from};
use crate::sim::schedule::{ControlPath, FullDeflections, Trigger, first_step_at};
use crate::sim::settle::Stop;

/// Integrates a run with a control schedule from `s0`: its spin up to the input (the scalar
/// path, [`simulate_from`]), then `[recovery] max_s` more with the schedule's controls,
/// measured by [`RecoveryTrack`]. A run that diverges, or under `on = "settled"` never
/// settles, before its input has no recovery (`None`).
pub fn simulate_scheduled(
    db: &Database,
    spec: &RunSpec,
    s0: State,
    history_every: usize,
) -> Result<RunResult> {
    let model = spec.aero_model(db)?;
    let Some(first) = spec.schedule.entries.first() else {
        return Ok(simulate_from(&model, spec, s0, history_every));
    };
    // A spec built in code, not read from a scenario, is checked here.
    check(spec)?;
    let (spin, k_in) = match first.trigger {
        Trigger::AfterTurns(n) => {
            // The step at which the turns come up, found by a first pass; the run is then
            // flown as one timed at that step (the same steps: the same states).
            match step_of_turns(&model, spec, s0, n) {
                Some(k) => (clipped(spec, k), Some(k)),
                None => {
                    // Never that many turns within the duration: no input.
                    let mut spin = spec.clone();
                    spin.stop = Stop::Duration;
                    return Ok(simulate_from(&model, &spin, s0, history_every));
                }
            }
        }
        _ => spin_phase(spec).expect("a timed or settled first entry has a spin phase"),
    };
    // (An input at t = 0 leaves no steps before it: the spin has no window, mode `none`.)
    let result = simulate_from(&model, &spin, s0, history_every);
    after_spin(db, spec, model, result, k_in, history_every)
}

fn check(spec: &RunSpec) -> Result<()> {
    spec.check_inputs()
        .map_err(|(f, m)| crate::error::Error::Invalid(format!("{}: {f}: {m}", spec.name)))
}

/// `spec` flown to step k only (its window clipped to what there is), to its full length.
fn clipped(spec: &RunSpec, k: usize) -> RunSpec {
    let mut spin = spec.clone();
    spin.duration_s = k as f64 * spec.dt_s;
    spin.window_s = spin.window_s.min(spin.duration_s);
    spin.stop = Stop::Duration;
    spin
}

/// The spin before a scheduled run's first input, as a plain run any kernel can fly (the SIMD
/// lanes do), and the input's step where it is known before the run: `after_s` clips the run
/// at its step, `on = "settled"` flies it settled (the input comes where it settles). `None`
/// for a run without a schedule, and for `after_turns`, whose step a first pass finds.
pub fn spin_phase(spec: &RunSpec) -> Option<(RunSpec, Option<usize>)> {
    let first = spec.schedule.entries.first()?;
    match first.trigger {
        Trigger::AfterS(t) => {
            let k = first_step_at(t, spec.dt_s);
            Some((clipped(spec, k), Some(k)))
        }
        Trigger::Settled => {
            let mut spin = spec.clone();
            spin.stop = Stop::Settled;
            Some((spin, None))
        }
        Trigger::AfterTurns(_) | Trigger::Stopped => None,
    }
}

/// The rest of a scheduled run after its spin phase: `result` is the phase's (from
/// [`spin_phase`], on any kernel, or the first pass of `after_turns`), `model` the spin's
/// controls', `k_in` the input's step where it was known before the phase. The schedule's
/// inputs are applied from there, `[recovery] max_s` more steps on the scalar path, measured by
/// [`RecoveryTrack`].
pub fn after_spin(
    db: &Database,
    spec: &RunSpec,
    model: crate::model::aero::AeroModel,
    mut result: RunResult,
    k_in: Option<usize>,
    history_every: usize,
) -> Result<RunResult> {
    let Some(first) = spec.schedule.entries.first() else {
        return Ok(result);
    };
    check(spec)?;
    let dt = spec.dt_s;
    if result.divergence.is_some() {
        return Ok(result);
    }
    let k_in = match k_in {
        Some(k) => k,
        // Settled before its duration ran out; else the input never came.
        None if result.steps < spec.steps() => result.steps,
        None => return Ok(result),
    };
    let t_in = k_in as f64 * dt;
    let mut s = result.final_state;
    let right = match result.characteristics.direction {
        Some(d) => d == crate::sim::spin::Direction::Right,
        None => s.vertical_rate() >= 0.0,
    };
    let full = FullDeflections::of(db);
    let mut path = ControlPath::new(spec.controls, dt);
    path.apply(first, k_in, right, &full);
    let applied = path.targets();
    // The later entries, first last: each waits for its step (after_s) or for the rotation to
    // stop (`on = "stopped"`), and for the entries before it.
    let mut later: Vec<&crate::sim::schedule::ScheduleEntry> =
        spec.schedule.entries[1..].iter().rev().collect();
    let body = RigidBody::from_airframe(&spec.effective_airframe());
    let mut current = model;
    let mut track = RecoveryTrack::new(spec.recovery, dt, right, t_in, s.pos[2]);
    let sample = |track: &mut RecoveryTrack, s: &State, m: &crate::model::aero::AeroModel| {
        let a = s.aero_state();
        track.push(
            s.vertical_rate().to_degrees(),
            a.flow.alpha_deg,
            s.pos[2],
            m.leaves_tables(&a),
        );
    };
    sample(&mut track, &s, &current);
    // Whether the airplane has rotated (|Omega_v| at or above the limit) since the latest
    // entry took effect: `on = "stopped"` waits for a rotation that stops, not for one that
    // was never there or dips for a sample at the input.
    let mut rotated = !track.rotation_stopped();
    let b_ft = spec.airframe.geometry.b_ft;
    let n = first_step_at(spec.recovery.max_s, dt);
    let mut diverged = None;
    let mut held = vec![(0.0, spec.controls)];
    for k in k_in..k_in + n {
        while let Some(&e) = later.last()
            && match e.trigger {
                Trigger::AfterS(t) => first_step_at(t, dt) <= k,
                Trigger::Stopped => rotated && track.rotation_stopped(),
                Trigger::Settled | Trigger::AfterTurns(_) => {
                    unreachable!("checked above: only the first entry is timed so")
                }
            }
        {
            path.apply(e, k, right, &full);
            later.pop();
            rotated = !track.rotation_stopped();
        }
        let c = path.at_step(k);
        if c != current.controls {
            held.push((k as f64 * dt, c));
            current = RunSpec {
                controls: c,
                ..spec.clone()
            }
            .aero_model(db)?;
        }
        let mut loads = AeroLoads::new(&current, &spec.airframe, spec.rho_slug_ft3);
        loads.tether = spec.effects.tether;
        s = rk4_step(&body, &loads, &s, dt);
        let t = (k + 1) as f64 * dt;
        result.steps = k + 1;
        if let Some(why) = divergence(&s, &spec.thresholds) {
            diverged = Some(format!("{why} at t = {t:.2} s, after the recovery input"));
            break;
        }
        if history_every > 0 && (k + 1).is_multiple_of(history_every) {
            result.history.push(HistoryRow::of(t, &s, b_ft));
        }
        sample(&mut track, &s, &current);
        rotated |= !track.rotation_stopped();
    }
    result.final_state = s;
    let mut outcome = track.finish(first.describe(), applied, diverged.is_some());
    outcome.controls = held;
    result.recovery = Some(outcome);
    result.divergence = diverged;
    Ok(result)
}

/// The first step at which the run from `s0` has turned `turns` times about the vertical
/// (|integral of Omega_v dt| / 360, the trapezoid rule over the steps, as `RecoveryTrack`
/// counts), within its duration; `None` if it never does or diverges first.
fn step_of_turns(
    model: &crate::model::aero::AeroModel,
    spec: &RunSpec,
    s0: State,
    turns: f64,
) -> Option<usize> {
    let body = RigidBody::from_airframe(&spec.effective_airframe());
    let mut loads = AeroLoads::new(model, &spec.airframe, spec.rho_slug_ft3);
    loads.tether = spec.effects.tether;
    let (mut s, mut last, mut integral) = (s0, s0.vertical_rate(), 0.0f64);
    for k in 0..spec.steps() {
        if integral.abs().to_degrees() / 360.0 >= turns {
            return Some(k);
        }
        s = rk4_step(&body, &loads, &s, spec.dt_s);
        if divergence(&s, &spec.thresholds).is_some() {
            return None;
        }
        let now = s.vertical_rate();
        integral += 0.5 * (last + now) * spec.dt_s;
        last = now;
    }
    None
}

/// What a scheduled run flown elsewhere (the GPU kernel) applied, replayed from the step
/// each entry took effect at (`applied`, in the schedule's order, `None` where it never did;
/// the first is the input's): the deflections the input commanded, and the controls the
/// steps held from the run's start to its `steps`-th ([`RecoveryOutcome::controls`]), as
/// [`after_spin`] records them step by step, for a spin to the right (`right`) or left.
///
/// [`RecoveryOutcome::controls`]: crate::sim::recovery::RecoveryOutcome::controls
pub fn controls_held(
    spec: &RunSpec,
    full: &FullDeflections,
    right: bool,
    applied: &[Option<usize>],
    steps: usize,
) -> (Controls, Vec<(f64, Controls)>) {
    let dt = spec.dt_s;
    let mut path = ControlPath::new(spec.controls, dt);
    let mut held = vec![(0.0, spec.controls)];
    let entries = &spec.schedule.entries;
    let Some((first, Some(k_in))) = entries.first().zip(applied.first().copied()) else {
        return (spec.controls, held);
    };
    path.apply(first, k_in, right, full);
    let input = path.targets();
    let mut current = spec.controls;
    for k in k_in..steps {
        for (e, _) in entries
            .iter()
            .zip(applied)
            .skip(1)
            .filter(|(_, a)| **a == Some(k))
        {
            path.apply(e, k, right, full);
        }
        let c = path.at_step(k);
        if c != current {
            held.push((k as f64 * dt, c));
            current = c;
        }
    }
    (input, held)
}

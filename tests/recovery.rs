//! Control schedules and spin recovery (`sim::schedule`, `sim::recovery`): a schedule that
//! changes nothing changes nothing, a step equals a restart, held pro-spin controls never
//! recover, and a scenario's schedule is checked field by field.

mod common;

use std::path::Path;

use spinx::explore::scenario::Scenario;
use spinx::sim::ensemble::simulate_run;
use spinx::sim::recovery::After;
use spinx::sim::run::{RunSpec, simulate_from};
use spinx::sim::schedule::{NamedInput, ScheduleEntry, Trigger};

fn entry(after_s: f64) -> ScheduleEntry {
    ScheduleEntry {
        trigger: Trigger::AfterS(after_s),
        rudder: None,
        aileron_left: None,
        aileron_right: None,
        elevator: None,
        rate_deg_s: None,
        recovery: None,
    }
}

/// b29r11 (rudder +30, a left oscillatory spin) with one entry at `after_s` and `max_s` after it.
fn scheduled(e: ScheduleEntry, max_s: f64) -> RunSpec {
    let mut s = common::b29r11(60.0);
    s.schedule.entries = vec![e];
    s.recovery.max_s = max_s;
    s
}

#[test]
fn a_schedule_that_sets_the_controls_they_have_changes_nothing_bit_for_bit() {
    let Some(db) = common::gtm() else { return };
    let s = scheduled(
        ScheduleEntry {
            rudder: Some(30.0),
            ..entry(10.0)
        },
        20.0,
    );
    let plain = common::b29r11(30.0);
    let model = plain.aero_model(db).unwrap();
    let a = simulate_run(db, &model, &s, 1).unwrap();
    let b = simulate_run(db, &model, &plain, 1).unwrap();
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.final_state, b.final_state);
    assert_eq!(a.history, b.history);
    let r = a.recovery.expect("the input came");
    assert_eq!(r.input_s, 1500.0 * s.dt_s);
}

#[test]
fn a_step_at_after_s_equals_a_restart_from_the_state_then() {
    let Some(db) = common::gtm() else { return };
    let s = scheduled(
        ScheduleEntry {
            rudder: Some(-30.0),
            elevator: Some(10.0),
            ..entry(12.5)
        },
        15.0,
    );
    let model = s.aero_model(db).unwrap();
    let whole = simulate_run(db, &model, &s, 0).unwrap();
    // The spin to 12.5 s, then a fresh run from its last state with the new controls.
    let s0 = s.initial.state().unwrap();
    let first = simulate_from(&model, &common::b29r11(12.5), s0, 0);
    let mut after = common::b29r11(15.0);
    after.controls.rudder = -30.0;
    after.controls.elevator = 10.0;
    let restarted = simulate_from(&after.aero_model(db).unwrap(), &after, first.final_state, 0);
    assert_eq!(whole.final_state, restarted.final_state);
    assert_eq!(whole.steps, first.steps + restarted.steps);
}

#[test]
fn after_turns_is_the_step_the_turns_come_up_and_flies_as_that_time() {
    let Some(db) = common::gtm() else { return };
    let by_turns = scheduled(
        ScheduleEntry {
            trigger: Trigger::AfterTurns(12.0),
            rudder: Some(-30.0),
            ..entry(0.0)
        },
        5.0,
    );
    let model = by_turns.aero_model(db).unwrap();
    let a = simulate_run(db, &model, &by_turns, 0).unwrap();
    let t_in = a.recovery.as_ref().expect("12 turns come up").input_s;
    // The turns by hand from a history of the same run: the trapezoid rule on Omega_v.
    let plain = common::b29r11(60.0);
    let h = simulate_run(db, &model, &plain, 1).unwrap();
    let k_in = (t_in / plain.dt_s).round() as usize;
    let turns_to = |k: usize| {
        let s = |i: usize| {
            let r = &h.history[i];
            // Omega_v from the history's attitude and body rates.
            let q = spinx::sim::dynamics::quat_from_euler(
                r.phi_deg.to_radians(),
                r.theta_deg.to_radians(),
                r.psi_deg.to_radians(),
            );
            let c = spinx::sim::dynamics::quat_to_dcm(q);
            let w = [r.p_deg_s, r.q_deg_s, r.r_deg_s];
            c[0][2] * w[0] + c[1][2] * w[1] + c[2][2] * w[2]
        };
        (1..=k)
            .map(|i| 0.5 * (s(i - 1) + s(i)) * plain.dt_s)
            .sum::<f64>()
            .abs()
            / 360.0
    };
    assert!(
        turns_to(k_in) >= 12.0 - 1e-6,
        "{} turns at {t_in} s",
        turns_to(k_in)
    );
    assert!(turns_to(k_in - 1) < 12.0 + 1e-6, "{}", turns_to(k_in - 1));
    // And the run equals one timed by after_s at that step.
    let by_time = scheduled(
        ScheduleEntry {
            rudder: Some(-30.0),
            ..entry(t_in)
        },
        5.0,
    );
    let b = simulate_run(db, &model, &by_time, 0).unwrap();
    assert_eq!(a.final_state, b.final_state);
    assert_eq!(a.characteristics, b.characteristics);
}

#[test]
fn pro_spin_controls_held_never_recover_and_count_the_turns_to_max_s() {
    let Some(db) = common::gtm() else { return };
    let s = scheduled(
        ScheduleEntry {
            rudder: Some(30.0),
            ..entry(30.0)
        },
        30.0,
    );
    let model = s.aero_model(db).unwrap();
    let r = simulate_run(db, &model, &s, 0).unwrap();
    let o = r.recovery.expect("the input came");
    assert!(!o.recovered);
    assert_eq!(o.recovery_s, None);
    assert_eq!(o.after, After::Spin);
    // The spin goes on as it was: 30 s at its seconds per turn over the window before.
    let per_turn = r.characteristics.mean_sec_per_turn.unwrap();
    let expected = 30.0 / per_turn;
    assert!(
        (o.turns - expected).abs() < 0.05 * expected,
        "{} turns against 30 s / {per_turn} s per turn = {expected}",
        o.turns
    );
}

#[test]
fn full_rudder_against_b29r11s_left_spin_stops_it_and_the_row_says_what_was_applied() {
    let Some(db) = common::gtm() else { return };
    let s = scheduled(
        ScheduleEntry {
            recovery: Some(NamedInput::RudderOnly),
            ..entry(30.0)
        },
        30.0,
    );
    let model = s.aero_model(db).unwrap();
    let r = simulate_run(db, &model, &s, 0).unwrap();
    let o = r.recovery.expect("the input came");
    // A left spin (rudder +30 TEL): full rudder against it is trailing edge right, the
    // table's end (45 deg).
    assert_eq!(o.applied.rudder, -45.0);
    assert_eq!(o.input, "rudder-only");
    // Held there, the rudder stops the left spin (in the model it then spins the other way:
    // a spin-tunnel pilot neutralizes the rudder as the rotation stops).
    assert_ne!(o.after, After::Spin, "{o:?}");
    assert!(o.altitude_lost_ft > 0.0);
}

#[test]
fn the_lanes_give_scheduled_runs_the_scalar_paths_result() {
    let Some(db) = common::gtm() else { return };
    let mut specs = vec![common::b29r11(20.0)];
    for (i, after) in [5.0, 7.5, 10.0].into_iter().enumerate() {
        let mut s = scheduled(
            ScheduleEntry {
                recovery: Some(NamedInput::Pare),
                rate_deg_s: Some(100.0),
                ..entry(after)
            },
            10.0,
        );
        s.name = format!("pare-{i}");
        specs.push(s);
    }
    // An input once the mode is decided (the lanes fly the settled spin phase), and one after
    // a number of turns (a first pass on the scalar path).
    let mut settled = scheduled(
        ScheduleEntry {
            trigger: Trigger::Settled,
            recovery: Some(NamedInput::RudderOnly),
            ..entry(0.0)
        },
        10.0,
    );
    settled.settle.start_s = 4.0;
    settled.name = "settled".into();
    specs.push(settled);
    let mut turns = scheduled(
        ScheduleEntry {
            trigger: Trigger::AfterTurns(3.0),
            recovery: Some(NamedInput::Pare),
            ..entry(0.0)
        },
        10.0,
    );
    turns.name = "turns".into();
    specs.push(turns);
    let lanes = spinx::sim::ensemble::simulate_ensemble_with(
        spinx::sim::ensemble::Kernel::Avx2x4,
        db,
        &specs,
    )
    .unwrap();
    for (s, l) in specs.iter().zip(&lanes) {
        let one = simulate_run(db, &s.aero_model(db).unwrap(), s, 0).unwrap();
        assert_eq!(one.recovery, l.recovery, "{}", s.name);
        assert_eq!(one.characteristics, l.characteristics, "{}", s.name);
        assert_eq!(one.steps, l.steps, "{}", s.name);
        if !s.schedule.is_empty() {
            assert_eq!(one.final_state, l.final_state, "{}", s.name);
            assert!(one.recovery.is_some(), "{}: no input came", s.name);
        }
    }
}

#[test]
fn on_stopped_waits_for_a_rotation_to_stop() {
    let Some(db) = common::gtm() else { return };
    // From wings-level flight (no rotation), the input at 0 s, then rudder neutral "once the
    // rotation stops": not at the input, where nothing rotates yet.
    let mut s = common::b29r11(10.0);
    s.initial = spinx::sim::initial::InitialCondition::Entry {
        alpha_deg: 10.0,
        v_fps: 60.0,
        heading_deg: 0.0,
    };
    s.recovery.max_s = 5.0;
    s.schedule.entries = vec![
        ScheduleEntry {
            rudder: Some(30.0),
            ..entry(0.0)
        },
        ScheduleEntry {
            trigger: Trigger::Stopped,
            rudder: Some(0.0),
            ..entry(0.0)
        },
    ];
    let r = simulate_run(db, &s.aero_model(db).unwrap(), &s, 0).unwrap();
    let o = r.recovery.expect("the input came");
    assert_eq!(o.input_s, 0.0);
    // The only controls held are the scenario's, or a change after the airplane rotated.
    assert!(
        o.controls.iter().skip(1).all(|(t, _)| *t > 0.0),
        "{:?}",
        o.controls
    );
    // A stopped entry first is refused.
    s.schedule.entries.swap(0, 1);
    let e = spinx::explore::axes::apply(
        &mut s,
        "controls.rudder",
        &spinx::explore::axes::AxisValue::Num(30.0),
    )
    .unwrap_err();
    assert!(e.contains("controls.schedule.0.on"), "{e}");
}

fn scenario_err(more: &str) -> String {
    let text = common::b29r11_text(60.0, more);
    Scenario::parse(Path::new("sc/t.toml"), &text)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_else(|| panic!("accepted: {more}"))
}

#[test]
fn bad_schedules_are_refused_naming_the_field() {
    let cases = [
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrecovery = \"pray\"\n",
            "controls.schedule.0.recovery",
            "pare, rudder-only, with-spin-aileron",
        ),
        (
            "[[controls.schedule]]\nafter_s = 90.0\nrudder = 0.0\n",
            "controls.schedule.0.after_s",
            "past the run's end",
        ),
        (
            "[[controls.schedule]]\nrudder = 0.0\n",
            "controls.schedule.0.after_s",
            "missing",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\n",
            "controls.schedule.0.rudder",
            "changes nothing",
        ),
        (
            "[[controls.schedule]]\non = \"stalled\"\nrudder = 0.0\n",
            "controls.schedule.0.on",
            "settled",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrudder = 0.0\n[[controls.schedule]]\nafter_s = 10.0\nelevator = 5.0\n",
            "controls.schedule.1.after_s",
            "before the entry above",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrudder = 0.0\nrate_deg_s = 0.0\n",
            "controls.schedule.0.rate_deg_s",
            "positive",
        ),
        (
            "[[controls.schedule]]\non = \"settled\"\nrudder = 0.0\n[[controls.schedule]]\nafter_s = 40.0\nrudder = 5.0\n",
            "controls.schedule.1.after_s",
            "on = \"stopped\"",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrudder = 0.0\n[[controls.schedule]]\nafter_turns = 3.0\nrudder = 5.0\n",
            "controls.schedule.1.after_turns",
            "first entry",
        ),
        (
            "[[controls.schedule]]\nafter_turns = 3.0\nafter_s = 2.0\nrudder = 5.0\n",
            "controls.schedule.0.after_turns",
            "not two",
        ),
        (
            "[[controls.schedule]]\non = \"stopped\"\nrudder = 0.0\n",
            "controls.schedule.0.on",
            "follows a recovery input",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrudder = 300.0\n",
            "controls.schedule.0.rudder",
            "surface deflection",
        ),
        (
            "[recovery]\nmax_s = 10.0\n",
            "recovery",
            "add [[controls.schedule]]",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrudder = 0.0\n[recovery]\nhold_s = -1.0\n",
            "recovery.hold_s",
            "at least 0",
        ),
        (
            "[[controls.schedule]]\nafter_s = 20.0\nrudder = 0.0\n[recovery]\nmax_z = 1.0\n",
            "max_z",
            "unknown field",
        ),
    ];
    for (more, field, why) in cases {
        let e = scenario_err(more);
        assert!(e.contains("sc/t.toml"), "{e}");
        assert!(e.contains(field), "`{field}` not in: {e}");
        assert!(e.contains(why), "`{why}` not in: {e}");
    }
    // stop = "settled" with a schedule: the input's own `on` says when.
    let text = common::b29r11_text(60.0, "")
        .replace("window_s = 30.0", "window_s = 30.0\nstop = \"settled\"")
        + "\n[[controls.schedule]]\nafter_s = 20.0\nrudder = 0.0\n";
    let e = Scenario::parse(Path::new("sc/t.toml"), &text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run.stop") && e.contains("on = \"settled\""),
        "{e}"
    );
}

#[test]
fn a_schedule_axis_sets_its_entry_and_refuses_one_the_run_lacks() {
    let mut s = scheduled(entry(20.0), 30.0);
    let v = spinx::explore::axes::AxisValue::Num(-20.0);
    spinx::explore::axes::apply(&mut s, "controls.schedule.0.rudder", &v).unwrap();
    assert_eq!(s.schedule.entries[0].rudder, Some(-20.0));
    let e = spinx::explore::axes::apply(&mut s, "controls.schedule.1.rudder", &v).unwrap_err();
    assert!(e.contains("has 1 entry"), "{e}");
    let big = spinx::explore::axes::AxisValue::Num(500.0);
    let e = spinx::explore::axes::apply(&mut s, "controls.schedule.0.elevator", &big).unwrap_err();
    assert!(e.contains("controls.schedule.0.elevator"), "{e}");
}

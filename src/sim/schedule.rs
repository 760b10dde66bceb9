//! Control schedules (`[[controls.schedule]]`): the controls a run changes to during its
//! flight, and when. The first entry is the run's recovery input (`sim::recovery` measures
//! what follows it); later entries apply in order after it.
//!
//! ```toml
//! [[controls.schedule]]
//! after_s = 20.0          # or: after_turns = 6, or on = "settled" (once the mode is
//!                         # decided), both the first entry only; a later entry
//!                         # also on = "stopped" (once the rotation has stopped)
//! rudder = -30.0          # any control not named keeps its value
//! elevator = 20.0
//! rate_deg_s = 150.0      # actuator rate limit, optional (default: a step)
//! recovery = "pare"       # optional: a named input (its surfaces; those named above win)
//! ```
//!
//! Timing: an entry takes effect at the first RK4 step whose start time, the step index times
//! dt (never dt added up), is at or past `after_s`. Each surface's actuator position is a
//! continuous, piecewise-linear function of time (moving toward its target at `rate_deg_s`),
//! and a step holds the position at its midpoint: exact for a step input, and second order in
//! dt for a ramp, as the RK4 step is over the deflection's effect.

use serde::{Deserialize, Serialize};

use crate::model::controls::Controls;

/// A named recovery input. "Full" is the end of the control table's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NamedInput {
    /// PARE: ailerons neutral, rudder full against the spin, elevator through neutral to full
    /// nose-down (trailing edge down).
    Pare,
    /// Rudder full against the spin; the other controls kept.
    RudderOnly,
    /// Rudder full against the spin and both ailerons full with the spin (stick into the
    /// spin); the elevator kept.
    WithSpinAileron,
}

impl NamedInput {
    pub const ALL: [NamedInput; 3] = [
        NamedInput::Pare,
        NamedInput::RudderOnly,
        NamedInput::WithSpinAileron,
    ];

    /// As a scenario and the results write it.
    pub fn name(self) -> &'static str {
        match self {
            NamedInput::Pare => "pare",
            NamedInput::RudderOnly => "rudder-only",
            NamedInput::WithSpinAileron => "with-spin-aileron",
        }
    }

    pub fn parse(name: &str) -> Option<NamedInput> {
        NamedInput::ALL.into_iter().find(|n| n.name() == name)
    }

    /// The surfaces it moves: rudder, left and right aileron, elevator.
    pub fn moves(self) -> [bool; 4] {
        match self {
            NamedInput::Pare => [true; 4],
            NamedInput::RudderOnly => [true, false, false, false],
            NamedInput::WithSpinAileron => [true, true, true, false],
        }
    }

    /// Its deflections, deg, for a spin to the right (`right`) or to the left, from the
    /// controls `c` it replaces and the tables' full deflections `full`.
    pub fn controls(self, c: Controls, right: bool, full: &FullDeflections) -> Controls {
        // Rudder +TEL yaws the nose left: against a right spin it is +TEL, against a left one
        // -TEL (trailing edge right).
        let anti_rudder = if right { full.rudder } else { -full.rudder };
        // Ailerons with a right spin: right up, left down (stick right), ailerons +TED.
        let (with_left, with_right) = if right {
            (full.aileron, -full.aileron)
        } else {
            (-full.aileron, full.aileron)
        };
        match self {
            NamedInput::Pare => Controls {
                rudder: anti_rudder,
                aileron_left: 0.0,
                aileron_right: 0.0,
                elevator: full.elevator_down,
            },
            NamedInput::RudderOnly => Controls {
                rudder: anti_rudder,
                ..c
            },
            NamedInput::WithSpinAileron => Controls {
                rudder: anti_rudder,
                aileron_left: with_left,
                aileron_right: with_right,
                ..c
            },
        }
    }
}

/// The largest deflections the control tables cover, deg: what "full" means in a named input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullDeflections {
    /// Rudder either way (the table and its mirror).
    pub rudder: f64,
    /// Aileron either way (each aileron's table).
    pub aileron: f64,
    /// Elevator trailing edge down: nose down.
    pub elevator_down: f64,
}

impl FullDeflections {
    /// From the database's control tables (their deflection axes).
    pub fn of(db: &crate::model::database::Database) -> FullDeflections {
        let range = |t: &crate::model::database::TermTable| {
            let a = t
                .table
                .axes
                .last()
                .expect("control tables have a deflection axis");
            (a.min(), a.max())
        };
        let (r0, r1) = range(&db.rudder);
        let (a0, a1) = range(&db.aileron_right);
        FullDeflections {
            rudder: r1.max(-r0),
            // Up and down alike (a with-spin input moves one of each): the smaller travel.
            aileron: a1.min(-a0),
            elevator_down: range(&db.elevator).1,
        }
    }
}

/// When an entry takes effect.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Trigger {
    /// At the first step starting at or past this time, s (from the run's start).
    AfterS(f64),
    /// At the first step starting once the airplane has turned this many times about the
    /// vertical since the run's start (the first entry only).
    AfterTurns(f64),
    /// Once the run's mode is decided (the settle rule of `sim::settle`; the first entry only).
    Settled,
    /// Once the rotation about the vertical has stopped, |Omega_v| below `[recovery]
    /// rate_deg_s`, after the entries before it (a later entry only): where a spin-tunnel
    /// pilot neutralizes the recovery controls.
    Stopped,
}

/// One entry of a schedule: when, what (each control `None` keeps its value), how fast.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduleEntry {
    pub trigger: Trigger,
    pub rudder: Option<f64>,
    pub aileron_left: Option<f64>,
    pub aileron_right: Option<f64>,
    pub elevator: Option<f64>,
    /// Actuator rate limit, deg/s; `None` is a step.
    pub rate_deg_s: Option<f64>,
    /// A named input, its surfaces under those named above.
    pub recovery: Option<NamedInput>,
}

impl ScheduleEntry {
    /// The deflections this entry commands, from the controls `c` it changes, for a spin to the
    /// right (`right`) or left.
    pub fn target(&self, c: Controls, right: bool, full: &FullDeflections) -> Controls {
        let base = self.recovery.map_or(c, |n| n.controls(c, right, full));
        Controls {
            rudder: self.rudder.unwrap_or(base.rudder),
            aileron_left: self.aileron_left.unwrap_or(base.aileron_left),
            aileron_right: self.aileron_right.unwrap_or(base.aileron_right),
            elevator: self.elevator.unwrap_or(base.elevator),
        }
    }

    /// The surfaces it moves (rudder, left and right aileron, elevator): those it names, and
    /// those its named input moves. The others keep moving as they were.
    pub fn moves(&self) -> [bool; 4] {
        let named = self.recovery.map_or([false; 4], NamedInput::moves);
        let set = [
            self.rudder,
            self.aileron_left,
            self.aileron_right,
            self.elevator,
        ];
        std::array::from_fn(|i| named[i] || set[i].is_some())
    }

    /// What the entry applies, in a few words: the named input, else the controls it sets.
    pub fn describe(&self) -> String {
        if let Some(n) = self.recovery {
            return n.name().to_owned();
        }
        let set: Vec<String> = [
            ("rudder", self.rudder),
            ("aileron_left", self.aileron_left),
            ("aileron_right", self.aileron_right),
            ("elevator", self.elevator),
        ]
        .iter()
        .filter_map(|(n, v)| v.map(|v| format!("{n} {}", crate::error::number(v))))
        .collect();
        if set.is_empty() {
            "none".to_owned()
        } else {
            set.join(" ")
        }
    }
}

/// The entries of `[[controls.schedule]]`, in the order they apply (empty: fixed controls).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Schedule {
    pub entries: Vec<ScheduleEntry>,
}

impl Schedule {
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Checks the entries: deflections and rates finite and in range, times in order and
    /// within the run (the input within its `duration_s`, later entries within `max_s` after
    /// it), `on = "settled"` only first and then no later `after_s`, `on = "stopped"` never
    /// first. A refusal is the field, as a scenario names it (`controls.schedule.N.rudder`),
    /// and why.
    pub fn check(
        &self,
        max_control_deg: f64,
        duration_s: f64,
        max_s: f64,
    ) -> std::result::Result<(), (String, String)> {
        let mut last = 0.0f64;
        // An input whose time is not known in advance.
        let settled_input = self
            .entries
            .first()
            .is_some_and(|e| matches!(e.trigger, Trigger::Settled | Trigger::AfterTurns(_)));
        for (i, e) in self.entries.iter().enumerate() {
            let field = |f: &str| format!("controls.schedule.{i}.{f}");
            match e.trigger {
                Trigger::AfterS(t) => {
                    if !(t.is_finite() && t >= 0.0) {
                        return Err((
                            field("after_s"),
                            format!(
                                "{} s: must be a finite time at or after the start (0 s)",
                                crate::error::number(t)
                            ),
                        ));
                    }
                    let end = if i == 0 {
                        duration_s
                    } else {
                        duration_s + max_s
                    };
                    if t > end {
                        return Err((
                            field("after_s"),
                            format!(
                                "{} s is past the run's end ({} s{}): the entry would never \
                                 take effect",
                                crate::error::number(t),
                                crate::error::number(end),
                                if i == 0 {
                                    ", its duration_s"
                                } else {
                                    ": duration_s and [recovery] max_s"
                                }
                            ),
                        ));
                    }
                    if settled_input {
                        return Err((
                            field("after_s"),
                            "after an input timed by on = \"settled\" or after_turns, whose \
                             time is not known in advance, time later entries with on = \
                             \"stopped\""
                                .into(),
                        ));
                    }
                    if t < last {
                        return Err((
                            field("after_s"),
                            format!(
                                "{} s comes before the entry above it ({} s): entries apply in \
                                 order, so list them by time",
                                crate::error::number(t),
                                crate::error::number(last)
                            ),
                        ));
                    }
                    last = t;
                }
                Trigger::AfterTurns(n) if i == 0 => {
                    if !(n.is_finite() && (0.0..=MAX_TURNS).contains(&n)) {
                        return Err((
                            field("after_turns"),
                            format!(
                                "{}: must be a number of turns from 0 to {MAX_TURNS}",
                                crate::error::number(n)
                            ),
                        ));
                    }
                }
                Trigger::AfterTurns(_) => {
                    return Err((
                        field("after_turns"),
                        "after_turns times the first entry (the recovery input) only; give \
                         later entries after_s or on = \"stopped\""
                            .into(),
                    ));
                }
                Trigger::Settled if i > 0 => {
                    return Err((
                        field("on"),
                        "on = \"settled\" times the first entry (the recovery input) only; give \
                         later entries after_s"
                            .into(),
                    ));
                }
                Trigger::Settled => {}
                Trigger::Stopped if i == 0 => {
                    return Err((
                        field("on"),
                        "on = \"stopped\" follows a recovery input: the first entry is the input \
                         (after_s or on = \"settled\")"
                            .into(),
                    ));
                }
                Trigger::Stopped => {}
            }
            for (f, v) in [
                ("rudder", e.rudder),
                ("aileron_left", e.aileron_left),
                ("aileron_right", e.aileron_right),
                ("elevator", e.elevator),
            ] {
                if let Some(v) = v
                    && !(v.is_finite() && v.abs() <= max_control_deg)
                {
                    return Err((
                        field(f),
                        format!(
                            "{} deg: must be a finite number from -{max_control_deg} to \
                             {max_control_deg} deg (a surface deflection)",
                            crate::error::number(v)
                        ),
                    ));
                }
            }
            if let Some(r) = e.rate_deg_s
                && !(r.is_finite() && r > 0.0)
            {
                return Err((
                    field("rate_deg_s"),
                    format!(
                        "{} deg/s: an actuator rate must be positive and finite (leave it out for \
                         a step)",
                        crate::error::number(r)
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The most turns `after_turns` may ask for: 10000, hours of spinning.
pub const MAX_TURNS: f64 = 10_000.0;

/// The first step whose start time, `k dt`, is at or past `t_s` (saturating: a time past 1e15
/// steps, or not finite, is "never").
pub fn first_step_at(t_s: f64, dt_s: f64) -> usize {
    let x = (t_s / dt_s).ceil();
    if x.is_nan() || x >= 1e15 {
        return usize::MAX;
    }
    let x = x.max(0.0);
    let mut k = x as usize;
    while k > 0 && (k - 1) as f64 * dt_s >= t_s {
        k -= 1;
    }
    while (k as f64) * dt_s < t_s {
        k += 1;
    }
    k
}

/// One surface's actuator: from `from` at time `t0`, toward `to` at `rate` deg/s (infinite: a
/// step).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Actuator {
    t0: f64,
    from: f64,
    to: f64,
    rate: f64,
}

impl Actuator {
    fn held(x: f64) -> Actuator {
        Actuator {
            t0: 0.0,
            from: x,
            to: x,
            rate: f64::INFINITY,
        }
    }

    /// The position at time `t`, deg.
    fn at(&self, t: f64) -> f64 {
        if t <= self.t0 {
            return self.from;
        }
        let d = self.to - self.from;
        let moved = (self.rate * (t - self.t0)).min(d.abs());
        self.from + moved.copysign(d)
    }
}

/// The surfaces' positions through a run as its entries take effect: the controls each step
/// holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlPath {
    dt_s: f64,
    surfaces: [Actuator; 4],
}

impl ControlPath {
    /// Controls `c` held from the start.
    pub fn new(c: Controls, dt_s: f64) -> ControlPath {
        ControlPath {
            dt_s,
            surfaces: [c.rudder, c.aileron_left, c.aileron_right, c.elevator].map(Actuator::held),
        }
    }

    /// The controls held over step `k` (from `k dt` to `(k + 1) dt`): the positions at its
    /// midpoint.
    pub fn at_step(&self, k: usize) -> Controls {
        let t = (k as f64 + 0.5) * self.dt_s;
        let [r, al, ar, e] = self.surfaces.map(|a| a.at(t));
        Controls {
            rudder: r,
            aileron_left: al,
            aileron_right: ar,
            elevator: e,
        }
    }

    /// The positions at the start of step `k`.
    fn at_start(&self, k: usize) -> [f64; 4] {
        let t = k as f64 * self.dt_s;
        self.surfaces.map(|a| a.at(t))
    }

    /// Entry `e` takes effect at step `k`: each surface it moves goes from where it is toward
    /// the entry's target (for a spin to the right, `right`, or left) at the entry's rate; the
    /// others go on as they were, toward their own targets.
    pub fn apply(&mut self, e: &ScheduleEntry, k: usize, right: bool, full: &FullDeflections) {
        let t0 = k as f64 * self.dt_s;
        let now = self.at_start(k);
        let to = e.target(self.targets(), right, full);
        let to = [to.rudder, to.aileron_left, to.aileron_right, to.elevator];
        let rate = e.rate_deg_s.unwrap_or(f64::INFINITY);
        for (i, moves) in e.moves().into_iter().enumerate() {
            if moves {
                self.surfaces[i] = Actuator {
                    t0,
                    from: now[i],
                    to: to[i],
                    rate,
                };
            }
        }
    }

    /// Where the surfaces are headed: the controls once every one has reached its target.
    pub fn targets(&self) -> Controls {
        let [r, al, ar, e] = self.surfaces.map(|a| a.to);
        Controls {
            rudder: r,
            aileron_left: al,
            aileron_right: ar,
            elevator: e,
        }
    }

    /// The time by which every surface has reached its target, s.
    pub fn settled_by(&self) -> f64 {
        self.surfaces
            .iter()
            .map(|a| {
                if a.rate.is_finite() {
                    a.t0 + (a.to - a.from).abs() / a.rate
                } else {
                    a.t0
                }
            })
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_step_at_a_time_counts_steps_not_sums() {
        let dt = 1.0 / 150.0;
        // 20 s is step 3000 exactly (3000 dt rounds to 20 in f64).
        assert_eq!(first_step_at(20.0, dt), 3000);
        assert_eq!(first_step_at(0.0, dt), 0);
        assert_eq!(first_step_at(dt * 0.5, dt), 1);
        for k in [1usize, 7, 150, 2999, 4500] {
            let t = k as f64 * dt;
            assert_eq!(first_step_at(t, dt), k, "t = {t}");
            assert!(first_step_at(t, dt) as f64 * dt >= t);
        }
    }

    #[test]
    fn a_rate_limited_surface_moves_at_its_rate_and_stops_at_its_target() {
        let dt = 0.01;
        let mut p = ControlPath::new(
            Controls {
                rudder: 30.0,
                ..Default::default()
            },
            dt,
        );
        let e = ScheduleEntry {
            trigger: Trigger::AfterS(1.0),
            rudder: Some(-30.0),
            aileron_left: None,
            aileron_right: None,
            elevator: None,
            rate_deg_s: Some(150.0),
            recovery: None,
        };
        let full = FullDeflections {
            rudder: 30.0,
            aileron: 20.0,
            elevator_down: 20.0,
        };
        p.apply(&e, 100, true, &full);
        assert_eq!(p.at_step(99).rudder, 30.0);
        // Midpoint of step 100: 0.005 s of travel at 150 deg/s.
        assert!((p.at_step(100).rudder - (30.0 - 0.75)).abs() < 1e-9);
        // 60 deg at 150 deg/s: 0.4 s, 40 steps; the step whose midpoint is past 1.4 s holds -30.
        assert!(p.at_step(139).rudder > -30.0);
        assert_eq!(p.at_step(140).rudder, -30.0);
        assert!((p.settled_by() - 1.4).abs() < 1e-12);
    }

    #[test]
    fn a_later_entry_leaves_the_surfaces_it_does_not_name_moving() {
        let dt = 0.01;
        let full = FullDeflections {
            rudder: 45.0,
            aileron: 30.0,
            elevator_down: 20.0,
        };
        let mut p = ControlPath::new(
            Controls {
                rudder: -30.0,
                ..Default::default()
            },
            dt,
        );
        let pare = ScheduleEntry {
            trigger: Trigger::AfterS(1.0),
            rudder: None,
            aileron_left: None,
            aileron_right: None,
            elevator: None,
            rate_deg_s: Some(100.0),
            recovery: Some(NamedInput::Pare),
        };
        // A right spin: PARE's rudder goes from -30 to +45 at 100 deg/s, 0.75 s.
        p.apply(&pare, 100, true, &full);
        let neutral_elevator = ScheduleEntry {
            trigger: Trigger::AfterS(1.2),
            elevator: Some(0.0),
            rate_deg_s: None,
            recovery: None,
            ..pare.clone()
        };
        p.apply(&neutral_elevator, 120, true, &full);
        // The rudder goes on at its rate to its target; the elevator steps to 0.
        assert!((p.at_step(130).rudder - (-30.0 + 100.0 * 0.305)).abs() < 1e-9);
        assert_eq!(p.at_step(200).rudder, 45.0);
        assert_eq!(p.at_step(121).elevator, 0.0);
        assert_eq!(p.targets().elevator, 0.0);
    }

    #[test]
    fn a_time_past_any_run_never_comes_and_does_not_overflow() {
        assert_eq!(first_step_at(1e20, 1.0 / 150.0), usize::MAX);
        assert_eq!(first_step_at(f64::INFINITY, 1.0 / 150.0), usize::MAX);
        assert_eq!(first_step_at(f64::NAN, 1.0 / 150.0), usize::MAX);
    }

    #[test]
    fn named_inputs_oppose_the_spin_with_the_rudder() {
        let full = FullDeflections {
            rudder: 30.0,
            aileron: 20.0,
            elevator_down: 20.0,
        };
        let c = Controls {
            rudder: 30.0,
            aileron_left: -20.0,
            aileron_right: 20.0,
            elevator: -10.0,
        };
        // Rudder +30 (TEL) is a left spin: PARE puts it at -30, ailerons 0, elevator down.
        let p = NamedInput::Pare.controls(c, false, &full);
        assert_eq!(
            (p.rudder, p.aileron_left, p.aileron_right, p.elevator),
            (-30.0, 0.0, 0.0, 20.0)
        );
        let r = NamedInput::RudderOnly.controls(c, false, &full);
        assert_eq!(
            (r.rudder, r.elevator, r.aileron_right),
            (-30.0, -10.0, 20.0)
        );
        // With a left spin: left aileron up, right down, as `controls.aileron_with_spin`.
        let w = NamedInput::WithSpinAileron.controls(c, false, &full);
        assert_eq!((w.aileron_left, w.aileron_right), (-20.0, 20.0));
        let w = NamedInput::WithSpinAileron.controls(c, true, &full);
        assert_eq!(
            (w.rudder, w.aileron_left, w.aileron_right),
            (30.0, 20.0, -20.0)
        );
    }
}

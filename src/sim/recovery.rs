//! Spin recovery: what a run with a control schedule (`sim::schedule`, flown by
//! `sim::scheduled`) does after its recovery input, the schedule's first entry, measured.
//!
//! - The spin's characteristics are those of the window before the input (the last
//!   `window_s` of it, or the settled blocks under `on = "settled"`), so a row says which spin
//!   it recovered from.
//! - Omega_v is the body angular velocity's component along the local vertical, deg/s, signed
//!   with the spin (positive: the sense it spun in before the input).
//! - **Recovered** at the first time t_r after the input at which |Omega_v| < `rate_deg_s` and
//!   |alpha| < `alpha_deg` hold together for `hold_s`; t_r is the start of that interval (|alpha|:
//!   an inverted stall is no recovery).
//! - **Turns for recovery**: |integral of Omega_v dt| / 360 from the input to t_r (to `max_s`
//!   past the input where it never recovers, or to its divergence); the trapezoid rule over
//!   the steps. The integral is signed: turns the other way after a reversal count against.
//! - **Altitude lost**: the fall of the CG over the same interval.
//! - **What follows** ([`After`]): the last [`AFTER_WINDOW_S`] of the `max_s` flown after the
//!   input, as a dive, a spin (the same sense or reversed), a spiral, a stall or tumbling.
//!
//! The tables were measured for the developed spin: the thesis calls the model unvalidated in
//! the recovery phase (section 5), so [`RecoveryOutcome::extrapolated_share`] says how much of
//! it the lookups covered.

use serde::{Deserialize, Serialize};

use crate::sim::schedule::first_step_at;

/// What follows the input is judged over its last this many seconds (at most half of
/// `max_s`).
pub const AFTER_WINDOW_S: f64 = 5.0;

/// |alpha| beyond this in the window is tumbling, deg: the relative wind from behind the wing.
pub const TUMBLING_ALPHA_DEG: f64 = 90.0;

/// The recovery criterion (`[recovery]` in a scenario). Every default is stated with its unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecoveryRules {
    /// |Omega_v| below this, deg/s. Default 30. Also where `on = "stopped"` sees the rotation
    /// stopped.
    pub rate_deg_s: f64,
    /// |Angle of attack| below this, deg. Default 20.
    pub alpha_deg: f64,
    /// Both held for this long, s. Default 0.5.
    pub hold_s: f64,
    /// Flown this long after the input, s; a run not recovered by then has not recovered.
    /// Default 30.
    pub max_s: f64,
}

impl Default for RecoveryRules {
    fn default() -> Self {
        RecoveryRules {
            rate_deg_s: 30.0,
            alpha_deg: 20.0,
            hold_s: 0.5,
            max_s: 30.0,
        }
    }
}

impl RecoveryRules {
    /// Each tunable finite and in range; a refusal names its field.
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let n = crate::error::number;
        if !(self.rate_deg_s.is_finite() && self.rate_deg_s > 0.0) {
            return Err((
                "recovery.rate_deg_s",
                format!("{} deg/s: must be positive", n(self.rate_deg_s)),
            ));
        }
        if !(self.alpha_deg.is_finite() && self.alpha_deg > 0.0 && self.alpha_deg <= 90.0) {
            return Err((
                "recovery.alpha_deg",
                format!(
                    "{} deg: must be above 0 and at most 90 deg",
                    n(self.alpha_deg)
                ),
            ));
        }
        if !(self.max_s.is_finite() && self.max_s > 0.0 && self.max_s <= 3600.0) {
            return Err((
                "recovery.max_s",
                format!("{} s: must be positive, at most 3600 s", n(self.max_s)),
            ));
        }
        if !(self.hold_s.is_finite() && self.hold_s >= 0.0 && self.hold_s < self.max_s) {
            return Err((
                "recovery.hold_s",
                format!(
                    "{} s: must be at least 0 and below max_s ({} s)",
                    n(self.hold_s),
                    n(self.max_s)
                ),
            ));
        }
        Ok(())
    }
}

/// What the airplane does at the end of the time flown after the input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum After {
    /// Alpha below `alpha_deg` and |Omega_v| below `rate_deg_s`: flying, out of the spin.
    Dive,
    /// Still rotating with the spin, stalled.
    Spin,
    /// Rotating against the spin it had, stalled: the input reversed it.
    ReversedSpin,
    /// Rotating at alpha below minus `alpha_deg`: an inverted spin.
    InvertedSpin,
    /// Rotating, unstalled.
    Spiral,
    /// Stalled (|alpha| at or above `alpha_deg`), not rotating.
    Stalled,
    /// The angle of attack past 90 deg either way within the window: the nose has gone over,
    /// end over end.
    Tumbling,
    /// The run diverged after the input.
    Divergent,
}

impl After {
    pub fn name(self) -> &'static str {
        match self {
            After::Dive => "dive",
            After::Spin => "spin",
            After::ReversedSpin => "reversed_spin",
            After::InvertedSpin => "inverted_spin",
            After::Spiral => "spiral",
            After::Stalled => "stalled",
            After::Tumbling => "tumbling",
            After::Divergent => "divergent",
        }
    }
}

/// A run's recovery, measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecoveryOutcome {
    /// The input (the schedule's first entry), as [`ScheduleEntry::describe`] writes it.
    ///
    /// [`ScheduleEntry::describe`]: crate::sim::schedule::ScheduleEntry::describe
    pub input: String,
    /// When it took effect, s (a step's start).
    pub input_s: f64,
    /// The deflections it commanded, deg.
    pub applied: crate::model::controls::Controls,
    pub recovered: bool,
    pub turns: f64,
    /// t_r minus the input time, s; `None` where it did not recover.
    pub recovery_s: Option<f64>,
    /// Fall of the CG from the input to t_r (to `max_s` where it did not recover), ft.
    pub altitude_lost_ft: f64,
    pub after: After,
    /// The fraction of the steps after the input at which any lookup left its table.
    pub extrapolated_share: f64,
    /// The controls the steps held, from the run's start: (time s, controls) at the start of
    /// each step that held new ones (every step of a rate-limited ramp).
    pub controls: Vec<(f64, crate::model::controls::Controls)>,
}

/// The first sample after the input (sample 0 is at the input, sample j at j dt past it)
/// that the window of what follows counts: the last [`AFTER_WINDOW_S`] (at most half) of
/// `max_s`, a nanosecond's slack for the rounding of j dt.
pub fn window_from_sample(rules: &RecoveryRules, dt_s: f64) -> usize {
    let window = AFTER_WINDOW_S.min(rules.max_s / 2.0);
    first_step_at(rules.max_s - window - 1e-9, dt_s)
}

/// The bookkeeping of the recovery criterion, one sample per step from the input on.
#[derive(Debug, Clone)]
pub struct RecoveryTrack {
    rules: RecoveryRules,
    dt_s: f64,
    /// +1 for a spin to the right, -1 to the left.
    sense: f64,
    t_in: f64,
    z_in: f64,
    hold_steps: usize,
    window_from: usize,
    raw: RawTrack,
}

/// What a [`RecoveryTrack`] has counted, sample by sample: the kernel keeps the same figures
/// per lane (`Rec` of shaders/recovery.wgsl) and hands them back to be finished here.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawTrack {
    /// Samples taken (0: none yet; the first is at the input).
    pub n: usize,
    /// The latest Omega_v, signed with the spin, deg/s.
    pub last_rate: f64,
    /// Integral of the signed Omega_v, deg.
    pub integral_deg: f64,
    /// The CG's altitude at the latest sample, ft (down).
    pub z: f64,
    /// Where the criterion began to hold: sample index, integral then, altitude then.
    pub candidate: Option<(usize, f64, f64)>,
    /// Where it began to hold for `hold_s`: the same.
    pub recovered: Option<(usize, f64, f64)>,
    /// Samples after the first at which a lookup left its table.
    pub extrapolated: usize,
    /// The window of what follows: samples, sums of the signed rate and of alpha, the
    /// largest |alpha| (deg).
    pub win_n: usize,
    pub win_rate: f64,
    pub win_alpha: f64,
    pub win_max_alpha: f64,
}

impl RecoveryTrack {
    /// From the input at `t_in` (s) at altitude `z_in` (ft, down), for a spin to the right
    /// (`right`) or left, with steps of `dt_s`.
    pub fn new(rules: RecoveryRules, dt_s: f64, right: bool, t_in: f64, z_in: f64) -> Self {
        let raw = RawTrack {
            z: z_in,
            ..RawTrack::default()
        };
        RecoveryTrack::from_raw(rules, dt_s, right, t_in, z_in, raw)
    }

    /// As [`RecoveryTrack::new`], having counted `raw` (the kernel's track, to finish).
    pub fn from_raw(
        rules: RecoveryRules,
        dt_s: f64,
        right: bool,
        t_in: f64,
        z_in: f64,
        raw: RawTrack,
    ) -> Self {
        RecoveryTrack {
            rules,
            dt_s,
            sense: if right { 1.0 } else { -1.0 },
            t_in,
            z_in,
            hold_steps: first_step_at(rules.hold_s, dt_s),
            window_from: window_from_sample(&rules, dt_s),
            raw,
        }
    }

    /// The next sample (sample j is at j dt past the input): Omega_v (deg/s, + right), alpha
    /// (deg), the CG's altitude z (ft, down), and whether a lookup left its table (the steps
    /// after the input count toward the share; the first sample is the input's own state).
    pub fn push(&mut self, omega_v_deg_s: f64, alpha_deg: f64, z_ft: f64, outside: bool) {
        let r = &mut self.raw;
        let rate = self.sense * omega_v_deg_s;
        if r.n > 0 {
            r.integral_deg += 0.5 * (r.last_rate + rate) * self.dt_s;
            r.extrapolated += usize::from(outside);
        }
        let j = r.n;
        r.n += 1;
        r.last_rate = rate;
        r.z = z_ft;
        // |alpha|: an inverted stall without rotation is no recovery.
        let holds = rate.abs() < self.rules.rate_deg_s && alpha_deg.abs() < self.rules.alpha_deg;
        if holds {
            let c = *r.candidate.get_or_insert((j, r.integral_deg, z_ft));
            if r.recovered.is_none() && j - c.0 >= self.hold_steps {
                r.recovered = Some(c);
            }
        } else {
            r.candidate = None;
        }
        if j >= self.window_from {
            r.win_max_alpha = r.win_max_alpha.max(alpha_deg.abs());
            r.win_n += 1;
            r.win_rate += rate;
            r.win_alpha += alpha_deg;
        }
    }

    /// Whether |Omega_v| at the latest sample is below `rate_deg_s`: the rotation has
    /// stopped (a spin-tunnel pilot neutralizes the controls then).
    pub fn rotation_stopped(&self) -> bool {
        self.raw.n > 0 && self.raw.last_rate.abs() < self.rules.rate_deg_s
    }

    /// The outcome, with `after` judged from the window (or given: a divergent run).
    pub fn finish(
        &self,
        input: String,
        applied: crate::model::controls::Controls,
        diverged: bool,
    ) -> RecoveryOutcome {
        let r = &self.raw;
        let steps = r.n.saturating_sub(1).max(1);
        let (recovered, turns, recovery_s, fall) = match r.recovered {
            Some((j0, integral, z)) => (
                true,
                integral.abs() / 360.0,
                Some(j0 as f64 * self.dt_s),
                z - self.z_in,
            ),
            None => (false, r.integral_deg.abs() / 360.0, None, r.z - self.z_in),
        };
        let after = if diverged {
            After::Divergent
        } else {
            let k = r.win_n.max(1) as f64;
            let (rate, alpha) = (r.win_rate / k, r.win_alpha / k);
            let rotating = rate.abs() >= self.rules.rate_deg_s;
            let stalled = alpha.abs() >= self.rules.alpha_deg;
            if r.win_max_alpha > TUMBLING_ALPHA_DEG {
                After::Tumbling
            } else if rotating && alpha <= -self.rules.alpha_deg {
                After::InvertedSpin
            } else if rotating && stalled {
                if rate > 0.0 {
                    After::Spin
                } else {
                    After::ReversedSpin
                }
            } else if rotating {
                After::Spiral
            } else if stalled {
                After::Stalled
            } else {
                After::Dive
            }
        };
        RecoveryOutcome {
            input,
            input_s: self.t_in,
            applied,
            recovered,
            turns,
            recovery_s,
            altitude_lost_ft: fall,
            after,
            extrapolated_share: r.extrapolated as f64 / steps as f64,
            controls: Vec::new(),
        }
    }
}

/// One value of a recovery column: CSV writes it as text, JSON and Python as its type.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Text(String),
    Num(f64),
    Bool(bool),
    Empty,
}

impl Cell {
    /// As a CSV cell (numbers in their shortest round-trip form).
    pub fn text(&self) -> String {
        match self {
            Cell::Text(s) => s.clone(),
            Cell::Num(x) => (x + 0.0).to_string(),
            Cell::Bool(b) => b.to_string(),
            Cell::Empty => String::new(),
        }
    }

    pub fn json(&self) -> serde_json::Value {
        match self {
            Cell::Text(s) => serde_json::Value::String(s.clone()),
            Cell::Num(x) => serde_json::json!(x),
            Cell::Bool(b) => serde_json::Value::Bool(*b),
            Cell::Empty => serde_json::Value::Null,
        }
    }
}

impl RecoveryOutcome {
    /// The columns a run with a schedule adds to its row, in order.
    pub const COLUMNS: [&'static str; 14] = [
        "recovery_input",
        "input_s",
        "recovery_rudder",
        "recovery_aileron_left",
        "recovery_aileron_right",
        "recovery_elevator",
        "recovered",
        "recovery_turns",
        "recovery_s",
        "altitude_lost_ft",
        "after_input",
        "extrapolated_share",
        "full_scale_recovery_s",
        "full_scale_altitude_lost_ft",
    ];

    /// The columns counted to `max_s` where the run did not recover: a map marks those runs
    /// rather than colour them.
    pub const COUNTED_TO_MAX: [&'static str; 5] = [
        "recovery_turns",
        "recovery_s",
        "altitude_lost_ft",
        "full_scale_recovery_s",
        "full_scale_altitude_lost_ft",
    ];

    /// The values of [`RecoveryOutcome::COLUMNS`] for a run whose schedule's first entry is
    /// `input` (described): all but the input empty where it never came (the run diverged
    /// first, or never settled). With the airframe's `scale` N, the time and fall at full
    /// scale (Froude: times x sqrt N, lengths x N); turns are the same at any scale.
    pub fn cells(o: Option<&RecoveryOutcome>, input: &str, scale: Option<f64>) -> [Cell; 14] {
        let Some(o) = o else {
            let mut c = std::array::from_fn(|_| Cell::Empty);
            c[0] = Cell::Text(format!("{input} (never applied)"));
            return c;
        };
        let opt = |x: Option<f64>| x.map_or(Cell::Empty, Cell::Num);
        // Times as step counts times dt, written to the microsecond (4500 steps of 1/150 s
        // is 30, not 30.000000000000004).
        let us = |t: f64| (t * 1e6).round() / 1e6;
        [
            Cell::Text(o.input.clone()),
            Cell::Num(us(o.input_s)),
            Cell::Num(o.applied.rudder),
            Cell::Num(o.applied.aileron_left),
            Cell::Num(o.applied.aileron_right),
            Cell::Num(o.applied.elevator),
            Cell::Bool(o.recovered),
            Cell::Num(o.turns),
            opt(o.recovery_s.map(us)),
            Cell::Num(o.altitude_lost_ft),
            Cell::Text(o.after.name().to_owned()),
            Cell::Num(o.extrapolated_share),
            opt(scale.and_then(|n| o.recovery_s.map(|s| us(s * n.sqrt())))),
            opt(scale.map(|n| o.altitude_lost_ft * n)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Omega_v = 200 e^(-t/2) deg/s with alpha at 10 deg: it falls below 30 deg/s at
    /// t* = 2 ln(200/30) = 3.794 s, and the turns to then are 200 * 2 * (1 - 30/200) / 360 =
    /// 0.9444, by hand.
    #[test]
    fn turns_for_a_prescribed_decay_equal_its_integral() {
        let dt = 1.0 / 150.0;
        let rules = RecoveryRules::default();
        let mut t = RecoveryTrack::new(rules, dt, false, 10.0, 0.0);
        let n = first_step_at(rules.max_s, dt);
        for j in 0..=n {
            let tau = j as f64 * dt;
            // A left spin: Omega_v negative; the fall at 50 ft/s.
            t.push(-200.0 * (-tau / 2.0).exp(), 10.0, 50.0 * tau, j > n / 2);
        }
        let o = t.finish("test".into(), Default::default(), false);
        let t_star = 2.0 * (200.0f64 / 30.0).ln();
        assert!(o.recovered);
        let t_r = o.recovery_s.unwrap();
        assert!(
            t_r >= t_star && t_r < t_star + dt,
            "t_r {t_r} against {t_star}"
        );
        assert!((o.turns - 0.9444).abs() < 1e-3, "turns {}", o.turns);
        assert!((o.altitude_lost_ft - 50.0 * t_r).abs() < 1e-9);
        assert_eq!(o.after, After::Dive);
        assert!((o.extrapolated_share - 0.5).abs() < 1e-3);
    }

    /// An inverted stall (alpha -40 deg) without rotation is not a recovery.
    #[test]
    fn an_inverted_stall_is_not_recovered() {
        let dt = 0.01;
        let rules = RecoveryRules {
            max_s: 5.0,
            ..RecoveryRules::default()
        };
        let mut t = RecoveryTrack::new(rules, dt, true, 0.0, 0.0);
        for _ in 0..=500 {
            t.push(5.0, -40.0, 0.0, false);
        }
        let o = t.finish("test".into(), Default::default(), false);
        assert!(!o.recovered);
        assert_eq!(o.after, After::Stalled);
    }

    /// A hold longer than the criterion's stretch is no recovery; the turns then run to max_s.
    #[test]
    fn a_criterion_met_too_briefly_is_not_recovery() {
        let dt = 0.01;
        let rules = RecoveryRules {
            max_s: 10.0,
            ..RecoveryRules::default()
        };
        let mut t = RecoveryTrack::new(rules, dt, true, 0.0, 0.0);
        for j in 0..=1000 {
            let tau = j as f64 * dt;
            // 100 deg/s with a 0.3 s dip to 10 deg/s at 2 s: shorter than hold_s = 0.5.
            let rate = if (2.0..2.3).contains(&tau) {
                10.0
            } else {
                100.0
            };
            t.push(rate, if rate < 30.0 { 5.0 } else { 40.0 }, 0.0, false);
        }
        let o = t.finish("test".into(), Default::default(), false);
        assert!(!o.recovered);
        assert_eq!(o.recovery_s, None);
        // 100 deg/s for 9.7 s and 10 deg/s for 0.3 s, about: 2.70 turns.
        assert!(
            (o.turns - (100.0 * 9.7 + 10.0 * 0.3) / 360.0).abs() < 0.01,
            "{}",
            o.turns
        );
        assert_eq!(o.after, After::Spin);
    }
}

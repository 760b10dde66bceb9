//! Spin-mode characteristics over a developed-spin window (MODEL.md section 7, thesis 4.3.2)
//! and the mode label.
//!
//! Samples are accumulated online (running mean and variance), so the same accumulator serves
//! a CPU loop and, in the same form, a GPU kernel. "RMS" is the RMS deviation about the mean,
//! as in the thesis.
//!
//! Seconds per turn come from the spin heading: the integral of the body rates resolved on
//! the earth vertical. It advances like the Euler heading over a turn but stays defined when
//! the nose points straight down (steep spins pass near theta = -90 deg, where the Euler
//! heading is singular). The mean is the window length over the turns made in it; the RMS is
//! that of the durations of the complete turns in the window.

use serde::{Deserialize, Serialize};

/// The spin modes spinx distinguishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// No developed spin in the window (recovered, or too slow a rotation).
    None,
    /// A rotation that goes on (turns and Omega b/2V above the `none` limits) with the wing
    /// unstalled (mean alpha below [`ModeThresholds::min_alpha_deg`]): a steep descending
    /// turn gathering speed, not a spin (NASA's spin classes start at 20 deg).
    SpiralDive,
    /// Very steep, nearly steady spin (what the thesis' simulation found with ailerons with
    /// the spin).
    SteepNonoscillatory,
    /// A spin with sizeable oscillations of alpha, beta or rate (what the tunnel found).
    Oscillatory,
    /// Mean angle of attack at or above the flat-spin threshold.
    Flat,
    /// Tumbling or an incoherent rotation: the vertical rotation keeps changing sense, or
    /// alpha swings wildly.
    Erratic,
    /// The integration produced a non-finite value or left sane bounds.
    Divergent,
    /// The run never began: its `equilibrium` start found no steady spin to start on, or its
    /// `periodic` start's launch reached no orbit (the row's `divergence` column says why).
    /// Not a property of the airplane.
    NoStart,
}

impl Mode {
    pub const ALL: [Mode; 8] = [
        Mode::None,
        Mode::SpiralDive,
        Mode::SteepNonoscillatory,
        Mode::Oscillatory,
        Mode::Flat,
        Mode::Erratic,
        Mode::Divergent,
        Mode::NoStart,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Mode::None => "none",
            Mode::SpiralDive => "spiral_dive",
            Mode::SteepNonoscillatory => "steep_nonoscillatory",
            Mode::Oscillatory => "oscillatory",
            Mode::Flat => "flat",
            Mode::Erratic => "erratic",
            Mode::Divergent => "divergent",
            Mode::NoStart => "no_start",
        }
    }

    /// The mode in words, for legends.
    pub fn label(self) -> &'static str {
        match self {
            Mode::None => "no spin",
            Mode::SpiralDive => "spiral dive",
            Mode::SteepNonoscillatory => "steep, non-oscillatory",
            Mode::Oscillatory => "oscillatory",
            Mode::Flat => "flat",
            Mode::Erratic => "erratic",
            Mode::Divergent => "divergent",
            Mode::NoStart => "no start",
        }
    }

    /// The mode named `name` (as [`Mode::name`] writes it).
    pub fn parse(name: &str) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Is it a developed spin (oscillatory, steep nonoscillatory or flat)?
    pub fn is_spin(self) -> bool {
        matches!(
            self,
            Mode::Oscillatory | Mode::SteepNonoscillatory | Mode::Flat
        )
    }

    /// A short name for tables.
    pub fn short(self) -> &'static str {
        match self {
            Mode::None => "none",
            Mode::SpiralDive => "spiral",
            Mode::SteepNonoscillatory => "steep",
            Mode::Oscillatory => "osc",
            Mode::Flat => "flat",
            Mode::Erratic => "erratic",
            Mode::Divergent => "div",
            Mode::NoStart => "nostart",
        }
    }
}

/// Sense of the rotation about the vertical: right (clockwise seen from above, r > 0) or left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Left,
    Right,
}

impl Direction {
    /// `"left"` or `"right"`, as the outputs write it (its serde name too).
    pub fn name(self) -> &'static str {
        match self {
            Direction::Left => "left",
            Direction::Right => "right",
        }
    }
}

/// Thresholds of the mode labels. Every default is stated with its unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModeThresholds {
    /// Fewer turns than this in the window: `none`. Default 1.0 turn.
    pub min_turns: f64,
    /// Mean nondimensional spin rate Omega b/(2V) below this: `none`. Default 0.02.
    pub min_spin_rate_hat: f64,
    /// The stall threshold, deg. A rotation (at least `min_turns` and `min_spin_rate_hat`,
    /// in one sense) at a mean angle of attack below it is a `spiral_dive`: the wing is not
    /// stalled, so it is not a spin; one without such a rotation is `none`. Default 12.
    pub min_alpha_deg: f64,
    /// Mean angle of attack at or above this (deg): `flat`. Default 65.
    pub flat_alpha_deg: f64,
    /// Fraction of the window in which the vertical rotation runs against the mean sense
    /// above this: `erratic`. Default 0.1.
    pub max_reversed_fraction: f64,
    /// RMS deviation of alpha above this (deg): `erratic` (tumbling). Default 25.
    pub erratic_rms_alpha_deg: f64,
    /// `steep_nonoscillatory` needs RMS alpha below this (deg). Default 2.0.
    pub steady_rms_alpha_deg: f64,
    /// ... and RMS beta below this (deg). Default 2.0.
    pub steady_rms_beta_deg: f64,
    /// ... and RMS spin rate below this fraction of its mean. Default 0.05.
    pub steady_rms_spin_rate_ratio: f64,
    /// Airspeed above this (ft/s) is divergence. Default 1000.
    pub max_speed_fps: f64,
    /// Angular rate magnitude above this (rad/s) is divergence. Default 100.
    pub max_rate_rad_s: f64,
}

impl Default for ModeThresholds {
    fn default() -> Self {
        ModeThresholds {
            min_turns: 1.0,
            min_spin_rate_hat: 0.02,
            min_alpha_deg: 12.0,
            flat_alpha_deg: 65.0,
            max_reversed_fraction: 0.1,
            erratic_rms_alpha_deg: 25.0,
            steady_rms_alpha_deg: 2.0,
            steady_rms_beta_deg: 2.0,
            steady_rms_spin_rate_ratio: 0.05,
            max_speed_fps: 1000.0,
            max_rate_rad_s: 100.0,
        }
    }
}

/// Running mean and variance (Welford).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Running {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Running {
    /// The statistics of `self`'s samples followed by `later`'s (Chan et al.'s pairwise
    /// update of the mean and the sum of squared deviations).
    pub fn merge(&self, later: &Running) -> Running {
        let n = self.n + later.n;
        if n == 0 {
            return Running::default();
        }
        let d = later.mean - self.mean;
        let (na, nb) = (self.n as f64, later.n as f64);
        Running {
            n,
            mean: self.mean + d * nb / n as f64,
            m2: self.m2 + later.m2 + d * d * na * nb / n as f64,
        }
    }

    #[inline]
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    pub fn count(&self) -> u64 {
        self.n
    }
    pub fn mean(&self) -> f64 {
        self.mean
    }
    /// RMS deviation about the mean (population form).
    pub fn rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.m2 / self.n as f64).max(0.0).sqrt()
        }
    }
}

/// One sample of the quantities the characteristics are made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub alpha_deg: f64,
    pub beta_deg: f64,
    /// Omega b / (2V), Omega = |omega|.
    pub spin_rate_hat: f64,
    pub v_fps: f64,
    /// Body rates resolved on the earth vertical, rad/s (positive: to the right).
    pub vertical_rate: f64,
}

/// Omega b / (2V) with Omega = |omega|.
pub fn spin_rate_hat(s: &crate::sim::dynamics::State, b_ft: f64) -> f64 {
    let v = s.speed().max(crate::model::aero::MIN_AIRSPEED_FPS);
    crate::sim::dynamics::norm3(s.omega) * b_ft / (2.0 * v)
}

impl Sample {
    /// The sample of the state `s` at time `t` (b_ft: the span, for Omega b / 2V).
    #[inline]
    pub fn of(t: f64, s: &crate::sim::dynamics::State, b_ft: f64) -> Sample {
        let a = s.aero_state();
        Sample {
            t,
            alpha_deg: a.flow.alpha_deg,
            beta_deg: a.beta_deg,
            spin_rate_hat: spin_rate_hat(s, b_ft),
            v_fps: a.v,
            vertical_rate: s.vertical_rate(),
        }
    }
}

/// The accumulator's contents as plain numbers: what the GPU kernel keeps per trajectory
/// (shaders/spin.wgsl), turned back into a [`SpinAccumulator`] so both paths share `finish`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawAccumulator {
    pub n: f64,
    /// (mean, sum of squared deviations) of alpha, beta, spin rate and speed.
    pub alpha: (f64, f64),
    pub beta: (f64, f64),
    pub rate: (f64, f64),
    pub speed: (f64, f64),
    pub heading: f64,
    pub first_t: f64,
    pub last_t: f64,
    pub last_vertical_rate: f64,
    pub n_pos: f64,
    pub n_neg: f64,
    pub last_crossing: f64,
    pub next_turn: f64,
    /// (count, mean, sum of squared deviations) of the complete turns' durations.
    pub turns: (f64, f64, f64),
}

/// Accumulates samples of the statistics window.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpinAccumulator {
    alpha: Running,
    beta: Running,
    rate: Running,
    speed: Running,
    /// Spin heading since the first sample, rad (trapezoidal integral of vertical_rate).
    heading: f64,
    first_t: Option<f64>,
    last: Option<Sample>,
    /// Samples with the vertical rate positive / negative.
    n_pos: u64,
    n_neg: u64,
    /// Times at which |heading| crossed successive multiples of 360 deg.
    last_crossing: Option<f64>,
    next_turn: f64,
    turn_durations: Running,
}

impl SpinAccumulator {
    pub fn new() -> Self {
        SpinAccumulator {
            next_turn: 1.0,
            ..Default::default()
        }
    }

    /// An empty accumulator that goes on from `prev`, the last sample of an earlier one: the
    /// heading integral starts at `prev`, whose statistics stay with the earlier accumulator.
    /// [`SpinAccumulator::merge`] of the two is one accumulator over both spans.
    pub fn continuing(prev: Sample) -> Self {
        SpinAccumulator {
            first_t: Some(prev.t),
            last: Some(prev),
            last_crossing: Some(prev.t),
            ..SpinAccumulator::new()
        }
    }

    /// One accumulator over `self`'s span followed by `later`'s, where `later` was begun with
    /// [`SpinAccumulator::continuing`] from `self`'s last sample.
    pub fn merge(&self, later: &SpinAccumulator) -> SpinAccumulator {
        let heading = self.heading + later.heading;
        SpinAccumulator {
            alpha: self.alpha.merge(&later.alpha),
            beta: self.beta.merge(&later.beta),
            rate: self.rate.merge(&later.rate),
            speed: self.speed.merge(&later.speed),
            heading,
            first_t: self.first_t.or(later.first_t),
            last: later.last.or(self.last),
            n_pos: self.n_pos + later.n_pos,
            n_neg: self.n_neg + later.n_neg,
            last_crossing: later.last_crossing.or(self.last_crossing),
            next_turn: (heading.abs() / std::f64::consts::TAU).floor() + 1.0,
            turn_durations: self.turn_durations.merge(&later.turn_durations),
        }
    }

    /// Whole turns of spin heading completed since the accumulator began.
    pub fn whole_turns(&self) -> u64 {
        (self.next_turn - 1.0).max(0.0) as u64
    }

    /// Seconds from the first sample (or the sample it continues from) to the last.
    pub fn span_s(&self) -> f64 {
        match (self.first_t, self.last) {
            (Some(t0), Some(l)) => l.t - t0,
            _ => 0.0,
        }
    }

    /// Rebuilds an accumulator from its raw contents.
    pub fn from_raw(r: &RawAccumulator) -> Self {
        let run = |n: f64, (mean, m2): (f64, f64)| Running {
            n: n as u64,
            mean,
            m2,
        };
        let n = r.n;
        SpinAccumulator {
            alpha: run(n, r.alpha),
            beta: run(n, r.beta),
            rate: run(n, r.rate),
            speed: run(n, r.speed),
            heading: r.heading,
            first_t: (n > 0.0).then_some(r.first_t),
            last: (n > 0.0).then_some(Sample {
                t: r.last_t,
                alpha_deg: 0.0,
                beta_deg: 0.0,
                spin_rate_hat: 0.0,
                v_fps: 0.0,
                vertical_rate: r.last_vertical_rate,
            }),
            n_pos: r.n_pos as u64,
            n_neg: r.n_neg as u64,
            last_crossing: (n > 0.0).then_some(r.last_crossing),
            next_turn: r.next_turn,
            turn_durations: run(r.turns.0, (r.turns.1, r.turns.2)),
        }
    }

    pub fn push(&mut self, s: Sample) {
        self.alpha.push(s.alpha_deg);
        self.beta.push(s.beta_deg);
        self.rate.push(s.spin_rate_hat);
        self.speed.push(s.v_fps);
        if s.vertical_rate > 0.0 {
            self.n_pos += 1;
        } else if s.vertical_rate < 0.0 {
            self.n_neg += 1;
        }
        match self.last {
            None => {
                self.first_t = Some(s.t);
                self.last_crossing = Some(s.t);
            }
            Some(prev) => {
                let dt = s.t - prev.t;
                let h0 = self.heading;
                self.heading += 0.5 * dt * (prev.vertical_rate + s.vertical_rate);
                // Turn crossings, in whichever sense the spin is going.
                let turns0 = h0.abs() / std::f64::consts::TAU;
                let turns1 = self.heading.abs() / std::f64::consts::TAU;
                while turns1 >= self.next_turn && turns1 > turns0 {
                    let f = (self.next_turn - turns0) / (turns1 - turns0);
                    let t_cross = prev.t + f * dt;
                    // Each complete 360 deg of spin heading since the window start is a turn.
                    if let Some(tc) = self.last_crossing {
                        self.turn_durations.push(t_cross - tc);
                    }
                    self.last_crossing = Some(t_cross);
                    self.next_turn += 1.0;
                }
            }
        }
        self.last = Some(s);
    }

    /// The characteristics and mode of the window.
    pub fn finish(&self, th: &ModeThresholds) -> SpinCharacteristics {
        let span = match (self.first_t, self.last) {
            (Some(t0), Some(l)) => l.t - t0,
            _ => 0.0,
        };
        let turns = self.heading.abs() / std::f64::consts::TAU;
        let mean_spt = (turns > 0.0 && span > 0.0).then(|| span / turns);
        let rms_spt = (self.turn_durations.count() > 0).then(|| self.turn_durations.rms());
        let direction = if self.heading > 0.0 {
            Some(Direction::Right)
        } else if self.heading < 0.0 {
            Some(Direction::Left)
        } else {
            None
        };
        let mut c = SpinCharacteristics {
            mean_alpha_deg: Some(self.alpha.mean()),
            rms_alpha_deg: Some(self.alpha.rms()),
            mean_beta_deg: Some(self.beta.mean()),
            rms_beta_deg: Some(self.beta.rms()),
            mean_spin_rate_hat: Some(self.rate.mean()),
            rms_spin_rate_hat: Some(self.rate.rms()),
            mean_sec_per_turn: mean_spt,
            rms_sec_per_turn: rms_spt,
            mean_v_fps: Some(self.speed.mean()),
            rms_v_fps: Some(self.speed.rms()),
            turns: Some(turns),
            mode: Mode::None,
            direction,
        };
        if self.alpha.count() == 0 {
            c.mode = Mode::None;
            return c;
        }
        if !c.all_finite() {
            return SpinCharacteristics::divergent();
        }
        let reversed = match direction {
            Some(Direction::Right) => self.n_neg,
            Some(Direction::Left) => self.n_pos,
            None => 0,
        } as f64
            / self.alpha.count() as f64;
        let mean_alpha = self.alpha.mean();
        let mean_rate = self.rate.mean();
        c.mode = if turns < th.min_turns || mean_rate < th.min_spin_rate_hat {
            Mode::None
        } else if mean_alpha < th.min_alpha_deg {
            // Unstalled: a rotation in one sense is a spiral dive; one that keeps reversing
            // is no developed motion at all.
            if reversed > th.max_reversed_fraction {
                Mode::None
            } else {
                Mode::SpiralDive
            }
        } else if reversed > th.max_reversed_fraction || self.alpha.rms() > th.erratic_rms_alpha_deg
        {
            Mode::Erratic
        } else if mean_alpha >= th.flat_alpha_deg {
            Mode::Flat
        } else if self.alpha.rms() < th.steady_rms_alpha_deg
            && self.beta.rms() < th.steady_rms_beta_deg
            && self.rate.rms() < th.steady_rms_spin_rate_ratio * mean_rate
        {
            Mode::SteepNonoscillatory
        } else {
            Mode::Oscillatory
        };
        c
    }
}

/// Spin characteristics of one run. `None` where a value does not exist (no complete turn,
/// or a divergent run), so no NaN ever reaches an output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpinCharacteristics {
    pub mean_alpha_deg: Option<f64>,
    pub rms_alpha_deg: Option<f64>,
    pub mean_beta_deg: Option<f64>,
    pub rms_beta_deg: Option<f64>,
    pub mean_spin_rate_hat: Option<f64>,
    pub rms_spin_rate_hat: Option<f64>,
    pub mean_sec_per_turn: Option<f64>,
    pub rms_sec_per_turn: Option<f64>,
    pub mean_v_fps: Option<f64>,
    pub rms_v_fps: Option<f64>,
    /// Turns about the vertical made in the window.
    pub turns: Option<f64>,
    pub mode: Mode,
    pub direction: Option<Direction>,
}

impl SpinCharacteristics {
    /// A run that never began (no steady spin for its equilibrium start).
    pub fn no_start() -> Self {
        SpinCharacteristics {
            mode: Mode::NoStart,
            ..Self::divergent()
        }
    }

    pub fn divergent() -> Self {
        SpinCharacteristics {
            mean_alpha_deg: None,
            rms_alpha_deg: None,
            mean_beta_deg: None,
            rms_beta_deg: None,
            mean_spin_rate_hat: None,
            rms_spin_rate_hat: None,
            mean_sec_per_turn: None,
            rms_sec_per_turn: None,
            mean_v_fps: None,
            rms_v_fps: None,
            turns: None,
            mode: Mode::Divergent,
            direction: None,
        }
    }

    /// The names of [`SpinCharacteristics::values`], in order.
    pub const NAMES: [&'static str; 11] = [
        "mean_alpha_deg",
        "rms_alpha_deg",
        "mean_beta_deg",
        "rms_beta_deg",
        "mean_spin_rate_hat",
        "rms_spin_rate_hat",
        "mean_sec_per_turn",
        "rms_sec_per_turn",
        "mean_v_fps",
        "rms_v_fps",
        "turns",
    ];

    /// The numeric characteristics, in the order of [`SpinCharacteristics::NAMES`].
    pub fn values(&self) -> [Option<f64>; 11] {
        [
            self.mean_alpha_deg,
            self.rms_alpha_deg,
            self.mean_beta_deg,
            self.rms_beta_deg,
            self.mean_spin_rate_hat,
            self.rms_spin_rate_hat,
            self.mean_sec_per_turn,
            self.rms_sec_per_turn,
            self.mean_v_fps,
            self.rms_v_fps,
            self.turns,
        ]
    }

    fn all_finite(&self) -> bool {
        self.values().iter().flatten().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steady(rate: f64, seconds: f64) -> SpinAccumulator {
        let mut acc = SpinAccumulator::new();
        let n = (seconds * 150.0) as usize;
        for i in 0..=n {
            let t = i as f64 / 150.0;
            acc.push(Sample {
                t,
                alpha_deg: 50.0 + 0.1 * (t * 3.0).sin(),
                beta_deg: 1.0,
                spin_rate_hat: 0.2,
                v_fps: 60.0,
                vertical_rate: rate,
            });
        }
        acc
    }

    #[test]
    fn steady_spin_turn_timing_and_label() {
        // 2 pi / 4 rad/s = 1.5708 s per turn, to the left.
        let c = steady(-4.0, 20.0).finish(&ModeThresholds::default());
        let spt = std::f64::consts::TAU / 4.0;
        assert!((c.mean_sec_per_turn.unwrap() - spt).abs() < 1e-9);
        assert!(c.rms_sec_per_turn.unwrap() < 1e-9);
        assert_eq!(c.direction, Some(Direction::Left));
        assert_eq!(c.mode, Mode::SteepNonoscillatory);
        assert!((c.turns.unwrap() - 20.0 / spt).abs() < 1e-9);
    }

    /// A run at `alpha_deg` turning at `rate` rad/s about the vertical (sense flipping every
    /// `flip_s` seconds, if given), Omega b/2V 0.04, 250 ft/s: a spiral dive's numbers.
    fn low(alpha_deg: f64, rate: f64, flip_s: Option<f64>, seconds: f64) -> SpinCharacteristics {
        let mut acc = SpinAccumulator::new();
        for i in 0..=(seconds * 150.0) as usize {
            let t = i as f64 / 150.0;
            let sense = match flip_s {
                Some(f) if (t / f) as u64 % 2 == 1 => -1.0,
                _ => 1.0,
            };
            acc.push(Sample {
                t,
                alpha_deg,
                beta_deg: 0.5,
                spin_rate_hat: 0.04,
                v_fps: 250.0,
                vertical_rate: sense * rate,
            });
        }
        acc.finish(&ModeThresholds::default())
    }

    #[test]
    fn a_rotation_below_the_stall_threshold_is_a_spiral_dive_not_none() {
        // 1.5 rad/s for 30 s: 7.2 turns to the right at alpha 4 deg (issue 28's runs: 5-25
        // turns at 3-5 deg and 180-300 ft/s).
        let c = low(4.0, 1.5, None, 30.0);
        assert_eq!(c.mode, Mode::SpiralDive);
        assert_eq!(c.direction, Some(Direction::Right));
        assert!(!c.mode.is_spin());
        // The same rotation at alpha 14 deg: stalled, so a spin.
        assert!(low(14.0, 1.5, None, 30.0).mode.is_spin());
        // Less than a turn, or a rotation that keeps reversing: no developed motion.
        assert_eq!(low(4.0, 0.1, None, 30.0).mode, Mode::None);
        assert_eq!(low(4.0, 1.5, Some(2.0), 30.0).mode, Mode::None);
        // At the threshold itself the wing is stalled (alpha >= min_alpha_deg spins).
        let th = ModeThresholds::default();
        assert!(low(th.min_alpha_deg, 1.5, None, 30.0).mode.is_spin());
    }

    #[test]
    fn no_rotation_is_none_and_never_nan() {
        let c = steady(0.0, 5.0).finish(&ModeThresholds::default());
        assert_eq!(c.mode, Mode::None);
        assert_eq!(c.mean_sec_per_turn, None);
        assert_eq!(c.direction, None);
    }

    #[test]
    fn non_finite_samples_are_divergent() {
        let mut acc = steady(3.0, 2.0);
        acc.push(Sample {
            t: 3.0,
            alpha_deg: f64::NAN,
            beta_deg: 0.0,
            spin_rate_hat: 0.1,
            v_fps: 50.0,
            vertical_rate: 3.0,
        });
        let c = acc.finish(&ModeThresholds::default());
        assert_eq!(c.mode, Mode::Divergent);
        assert_eq!(c.mean_alpha_deg, None);
    }

    #[test]
    fn merged_accumulators_equal_one_over_both_spans() {
        let sample = |i: usize| {
            let t = i as f64 / 150.0;
            Sample {
                t,
                alpha_deg: 50.0 + 8.0 * (t * 2.1).sin(),
                beta_deg: 3.0 * (t * 2.1).cos(),
                spin_rate_hat: 0.2 + 0.02 * (t * 1.3).sin(),
                v_fps: 60.0 + t,
                vertical_rate: -4.0 + 0.5 * (t * 2.1).sin(),
            }
        };
        let mut whole = SpinAccumulator::new();
        let mut first = SpinAccumulator::new();
        for i in 0..=1000 {
            whole.push(sample(i));
            first.push(sample(i));
        }
        let mut second = SpinAccumulator::continuing(sample(1000));
        for i in 1001..=2500 {
            whole.push(sample(i));
            second.push(sample(i));
        }
        let th = ModeThresholds::default();
        let (a, b) = (whole.finish(&th), first.merge(&second).finish(&th));
        assert_eq!(a.mode, b.mode);
        assert_eq!(a.direction, b.direction);
        for (x, y) in a.values().iter().zip(b.values()) {
            let (x, y) = (x.unwrap(), y.unwrap());
            // The turn durations differ only in where the second span's first turn starts.
            assert!((x - y).abs() < 0.02 * x.abs().max(1.0), "{x} vs {y}");
        }
        assert!((a.mean_alpha_deg.unwrap() - b.mean_alpha_deg.unwrap()).abs() < 1e-12);
        assert!((a.rms_alpha_deg.unwrap() - b.rms_alpha_deg.unwrap()).abs() < 1e-12);
        assert!((a.turns.unwrap() - b.turns.unwrap()).abs() < 1e-12);
    }

    #[test]
    fn running_rms_by_hand() {
        let mut r = Running::default();
        for x in [1.0, 2.0, 3.0, 4.0] {
            r.push(x);
        }
        assert_eq!(r.mean(), 2.5);
        assert!((r.rms() - 1.25f64.sqrt()).abs() < 1e-15);
    }
}

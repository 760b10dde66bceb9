//! Early termination (`[run] stop = "settled"`): a run ends as soon as its mode is decided,
//! instead of integrating its whole duration.
//!
//! - **Divergent** at once (as with `stop = "duration"`).
//! - **Unstalled** (`none` or `spiral_dive`): the angle of attack has stayed below the stall
//!   threshold ([`ModeThresholds::min_alpha_deg`]) for [`SettleRules::recovered_s`]; the
//!   characteristics are those of that stretch, whose mean alpha is below the threshold, so
//!   the label is `none`, or `spiral_dive` where it kept rotating.
//! - **A spin** (steep nonoscillatory, oscillatory or flat): from [`SettleRules::start_s`] on,
//!   time is cut into blocks of whole turns of spin heading (at least
//!   [`SettleRules::block_turns`] turns and [`SettleRules::block_s`] seconds each; whole turns,
//!   so that an oscillation once per turn averages out). Once the latest blocks (at least
//!   [`SettleRules::min_blocks`]) carry one label and the standard errors of their mean alpha
//!   and mean Omega b/2V are within the tolerances, the spin is steady and the run ends; its
//!   characteristics are those of those blocks together.
//!
//! A run that meets none of these (erratic, a slow rotation, a spin still developing) runs its
//! full duration and takes the usual window, so `settled` never decides a mode that the full
//! run could not have.

use serde::{Deserialize, Serialize};

use crate::sim::spin::{ModeThresholds, Sample, SpinAccumulator, SpinCharacteristics};

/// When a run stops: `"duration"` (its whole duration, the default) or `"settled"` (as soon as
/// its mode is decided, by [`SettleRules`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    #[default]
    Duration,
    Settled,
}

impl Stop {
    pub const ALL: [Stop; 2] = [Stop::Duration, Stop::Settled];

    pub fn name(self) -> &'static str {
        match self {
            Stop::Duration => "duration",
            Stop::Settled => "settled",
        }
    }

    /// The stop named `name` (as [`Stop::name`] writes it).
    pub fn parse(name: &str) -> Option<Stop> {
        Stop::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// The rules of `stop = "settled"` (`[settle]` in a scenario). Every default is stated with
/// its unit; they were chosen on the shipped sweeps and the thesis runs (the table is in
/// `results/README.md`; `tests/settle.rs` checks them at CI size).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SettleRules {
    /// No decision before this time (s): the launch or entry transient. Default 10.
    pub start_s: f64,
    /// A block spans at least this many whole turns of spin heading. Default 2.
    pub block_turns: u32,
    /// ... and at least this long (s). Default 4.
    pub block_s: f64,
    /// The fewest blocks a decided spin is averaged over. Default 3.
    pub min_blocks: u32,
    /// The most recent blocks kept (a longer steady stretch decides long before). Default 64.
    pub max_blocks: u32,
    /// Decided when the standard error of the mean alpha (from the block means) is at most
    /// this (deg). Default 0.15.
    pub se_mean_alpha_deg: f64,
    /// ... and that of the mean Omega b/(2V) at most this. Default 0.0015.
    pub se_mean_spin_rate_hat: f64,
    /// Alpha below [`ModeThresholds::min_alpha_deg`] for this long (s): recovered. Default 10.
    pub recovered_s: f64,
}

impl Default for SettleRules {
    fn default() -> Self {
        SettleRules {
            start_s: 10.0,
            block_turns: 2,
            block_s: 4.0,
            min_blocks: 3,
            max_blocks: 64,
            se_mean_alpha_deg: 0.15,
            se_mean_spin_rate_hat: 0.0015,
            recovered_s: 10.0,
        }
    }
}

impl SettleRules {
    /// Why these rules cannot work, naming the key (`settle.KEY`).
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let positive = [
            ("settle.block_s", self.block_s),
            ("settle.recovered_s", self.recovered_s),
            ("settle.se_mean_alpha_deg", self.se_mean_alpha_deg),
            ("settle.se_mean_spin_rate_hat", self.se_mean_spin_rate_hat),
        ];
        for (key, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err((key, format!("must be positive and finite, is {v}")));
            }
        }
        if !(self.start_s >= 0.0 && self.start_s.is_finite()) {
            return Err((
                "settle.start_s",
                format!("must be zero or positive, is {}", self.start_s),
            ));
        }
        if self.block_turns == 0 {
            return Err(("settle.block_turns", "must be at least 1".into()));
        }
        if self.min_blocks < 2 {
            return Err((
                "settle.min_blocks",
                "must be at least 2 (a standard error needs two block means)".into(),
            ));
        }
        if self.max_blocks < self.min_blocks {
            return Err((
                "settle.max_blocks",
                format!("must be at least min_blocks ({})", self.min_blocks),
            ));
        }
        Ok(())
    }
}

/// One finished block: its samples, and the means and label the decision looks at.
#[derive(Debug, Clone)]
struct Block {
    acc: SpinAccumulator,
    mean_alpha_deg: f64,
    mean_spin_rate_hat: f64,
    label: Option<(crate::sim::spin::Mode, Option<crate::sim::spin::Direction>)>,
}

/// Watches a run's samples and says when its mode is decided (the CPU path's rule; the GPU
/// kernel runs its twin per lane, `shaders/settle.wgsl`).
///
/// A spin's mean is that of a stretch of blocks (batch means, the classic estimate of a
/// steady simulation output's uncertainty): its standard error is the spread of the block
/// means over the square root of their number. Where the stretch starts is chosen as in
/// the marginal standard error rule (MSER): the start, among the older half of the kept
/// blocks, whose stretch has the smallest standard error, so that what is left of the
/// transient is cut off rather than averaged in.
#[derive(Debug, Clone)]
pub struct Settler {
    rules: SettleRules,
    th: ModeThresholds,
    /// Finished blocks, oldest first, and the block being filled.
    blocks: std::collections::VecDeque<Block>,
    block: Option<SpinAccumulator>,
    /// The samples since alpha went below the stall threshold.
    below: Option<SpinAccumulator>,
}

impl Settler {
    pub fn new(rules: SettleRules, th: ModeThresholds) -> Self {
        Settler {
            rules,
            th,
            blocks: Default::default(),
            block: None,
            below: None,
        }
    }

    /// Takes the next sample (every step, in time order); the characteristics once the run is
    /// decided.
    pub fn push(&mut self, s: Sample) -> Option<SpinCharacteristics> {
        if s.t < self.rules.start_s {
            return None;
        }
        // Recovered: the wing unstalled long enough.
        if s.alpha_deg < self.th.min_alpha_deg {
            let acc = self.below.get_or_insert_with(SpinAccumulator::new);
            acc.push(s);
            if acc.span_s() >= self.rules.recovered_s {
                return Some(acc.finish(&self.th));
            }
        } else {
            self.below = None;
        }
        // Spins: blocks of whole turns.
        let Some(block) = self.block.as_mut() else {
            let mut b = SpinAccumulator::new();
            b.push(s);
            self.block = Some(b);
            return None;
        };
        let turns_before = block.whole_turns();
        block.push(s);
        let turns = block.whole_turns();
        if !(turns > turns_before
            && turns >= u64::from(self.rules.block_turns)
            && block.span_s() >= self.rules.block_s)
        {
            return None;
        }
        let acc = std::mem::replace(block, SpinAccumulator::continuing(s));
        let c = acc.finish(&self.th);
        self.blocks.push_back(Block {
            mean_alpha_deg: c.mean_alpha_deg.unwrap_or(f64::NAN),
            mean_spin_rate_hat: c.mean_spin_rate_hat.unwrap_or(f64::NAN),
            label: c.mode.is_spin().then_some((c.mode, c.direction)),
            acc,
        });
        if self.blocks.len() > self.rules.max_blocks as usize {
            self.blocks.pop_front();
        }
        self.decide()
    }

    /// The characteristics of the steady stretch, if the last blocks make one.
    fn decide(&self) -> Option<SpinCharacteristics> {
        let k = self.blocks.len();
        let min = self.rules.min_blocks as usize;
        if k < min {
            return None;
        }
        // The stretch blocks[d..]: the start with the smallest standard error (in units of
        // the tolerances), among the older half.
        let (d, score) = (0..=(k / 2).min(k - min))
            .map(|d| (d, self.score(d)))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        if score > 1.0 {
            return None;
        }
        let stretch: Vec<&Block> = self.blocks.range(d..).collect();
        let label = stretch[0].label?;
        if stretch.iter().any(|b| b.label != Some(label)) {
            return None;
        }
        let merged = stretch[1..]
            .iter()
            .fold(stretch[0].acc.clone(), |m, b| m.merge(&b.acc));
        let c = merged.finish(&self.th);
        (c.mode == label.0).then_some(c)
    }

    /// The larger of the standard errors of mean alpha and mean Omega b/(2V) over
    /// blocks[d..], each over its tolerance (infinite where a block mean is not finite).
    fn score(&self, d: usize) -> f64 {
        let n = (self.blocks.len() - d) as f64;
        let se = |f: fn(&Block) -> f64| {
            let xs = self.blocks.range(d..).map(f);
            let mean = xs.clone().sum::<f64>() / n;
            let var = xs.map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
            (var / n).sqrt()
        };
        let r = &self.rules;
        let score = (se(|b| b.mean_alpha_deg) / r.se_mean_alpha_deg)
            .max(se(|b| b.mean_spin_rate_hat) / r.se_mean_spin_rate_hat);
        if score.is_finite() {
            score
        } else {
            f64::INFINITY
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spin_sample(t: f64, alpha_amp: f64) -> Sample {
        Sample {
            t,
            alpha_deg: 50.0 + alpha_amp * (t * 2.0).sin(),
            beta_deg: 0.5,
            spin_rate_hat: 0.2,
            v_fps: 60.0,
            // 2 s per turn, to the left.
            vertical_rate: -std::f64::consts::PI,
        }
    }

    fn run(f: impl Fn(f64) -> Sample, seconds: f64) -> Option<(f64, SpinCharacteristics)> {
        let mut s = Settler::new(SettleRules::default(), ModeThresholds::default());
        (1..=(seconds * 150.0) as usize)
            .map(|i| f(i as f64 / 150.0))
            .find_map(|x| s.push(x).map(|c| (x.t, c)))
    }

    #[test]
    fn a_steady_spin_ends_after_three_blocks_past_the_start() {
        // Blocks of 2 whole turns (4 s) from t = 10 s: three of them, the fewest averaged,
        // end at t = 22 s.
        let (t, c) = run(|t| spin_sample(t, 0.5), 60.0).expect("settles");
        assert!((t - 22.0).abs() < 0.02, "{t}");
        assert_eq!(c.mode, crate::sim::spin::Mode::SteepNonoscillatory);
        assert!((c.turns.unwrap() - 6.0).abs() < 0.01);
        assert!((c.mean_sec_per_turn.unwrap() - 2.0).abs() < 1e-3);
    }

    #[test]
    fn a_drifting_spin_does_not_settle() {
        // Mean alpha climbs 0.1 deg/s: successive 4 s blocks differ by 0.4 deg, a standard
        // error of 0.23 deg over three.
        let drift = |t: f64| Sample {
            alpha_deg: 30.0 + 0.1 * t,
            ..spin_sample(t, 0.5)
        };
        assert!(run(drift, 60.0).is_none());
    }

    #[test]
    fn a_recovered_run_is_none_after_the_hold() {
        let recovered = |t: f64| Sample {
            alpha_deg: 5.0,
            spin_rate_hat: 0.0,
            vertical_rate: 0.0,
            ..spin_sample(t, 0.0)
        };
        let (t, c) = run(recovered, 60.0).expect("settles");
        assert!((t - 20.0).abs() < 0.02, "{t}");
        assert_eq!(c.mode, crate::sim::spin::Mode::None);
    }

    #[test]
    fn bad_rules_name_their_key() {
        let r = SettleRules {
            block_s: 0.0,
            ..Default::default()
        };
        assert_eq!(r.check().unwrap_err().0, "settle.block_s");
    }
}

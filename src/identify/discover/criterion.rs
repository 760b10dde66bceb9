//! What the selection judges and how: its tunables (`Criterion`, each with its default) and
//! one candidate effect's fit against the baseline (`Candidate`).

use serde::Serialize;

use crate::model::effects::Tether;

use super::catalog::Effect;
use super::verdict::named_as_map;

/// Tunables of the selection, each with its default.
#[derive(Debug, Clone, Copy)]
pub struct Criterion {
    /// Rate of the samples the fit and the F test use, Hz (every k-th reduced sample, k the
    /// run's rate over this, rounded: 150 Hz / 15). 10.
    pub sample_hz: f64,
    /// Significance level of the partial F test, per candidate. 0.001 (with eight
    /// candidates, a false alarm on data without an effect in fewer than 1 in 100 runs if
    /// the effective sample size is right).
    pub significance: f64,
    /// Smallest share of the weighted residual an effect must remove. 0.05 (on the seeded
    /// campaign no false alarm on `none`, which never exceeds 1%).
    pub min_reduction: f64,
    /// Tether attachment point above the CG, ft. `Tether::DEFAULT_ARM_FT` (0.42).
    pub tether_arm_ft: f64,
    /// A tether is clean when the rearward forces implied by CX alone and by Cm alone agree
    /// within this fraction of their mean. 0.3.
    pub tether_consistency: f64,
    /// Samples before this time are skipped (the launch transient), s. 2.
    pub skip_s: f64,
    /// Estimate the pitot record's error at each update with every candidate (a nuisance
    /// parameter per update, joined linearly like the record): a 1 ft/s error in V_T scales
    /// qbar by 3% for a second, which otherwise swamps the smaller effects. true.
    pub estimate_tunnel_speed: bool,
    /// Pitot updates closer than this are merged for that estimate (a record updated at every
    /// sample must not get a parameter per sample), s. 0.5.
    pub tunnel_knot_spacing_s: f64,
    /// Significance level of the test that the named effect explains more than the runner-up
    /// (the partial F of its columns added to the runner-up's: the encompassing test of
    /// non-nested models); not significant: `ambiguous`. 0.01.
    pub ambiguity_significance: f64,
    /// ... or when the two corrections correlate at least this much over the run (either
    /// sign). 0.75 (on the seeded campaign a loss of rudder power and a yaw asymmetry
    /// correlate at 0.78-0.98 in one steady spin, one elevator draw's runner-up at 0.76, every
    /// other pair below 0.55).
    pub ambiguity_correlation: f64,
    /// After the fit, a slow residual above this many times what the noise leaves in it
    /// (`regress::residual_over_noise`, over one second) is `unexplained`. 0.6 (noise alone
    /// gives 0.1-0.3 on the seeded campaign; gusts of 3 ft/s over 2 s, which no catalog effect
    /// holds, give 0.8).
    pub unexplained_ratio: f64,
    /// Refits of the residual bootstrap that checks the named effect's standard errors. 200.
    pub bootstrap_draws: usize,
    /// Refits of the named effects with axis weights from the residual they leave (the noise
    /// of each axis; `refit_noise_weighted`), for their parameters and standard errors. 2 (a
    /// third moves them by less than 0.1% of their standard errors on 20 drawn runs of five
    /// effects). 0 counts as 1: the named parameters are always refitted.
    pub noise_weight_refits: usize,
    /// Ixz's columns are made of the measured state (products of the body rates, and the
    /// model's moments at alpha, beta, V) through a low-pass at this cutoff, Hz. 2. The
    /// measured coefficients carry the same rate noise (the reduction's q r, p r terms): a
    /// regressor with that noise in it is correlated with the residual's, and the fit is
    /// biased (on the seeded campaign Ixz came out 4-18% low with noise and within 1%
    /// without); the spin's own oscillation lies well below 2 Hz. In a campaign's final fit
    /// these columns are Ixz's instrument and the measured term its regressor
    /// (`campaign_fit::joint_iv`), so the low-pass's loss of the spin's faster content no
    /// longer biases the value (noise-free campaigns: Ixz +0.5% -> +0.07%); a lower cutoff
    /// makes a weak instrument (1 Hz: Ixz 7.5% low with noise, 0.5 Hz: 44%).
    pub ixz_state_cutoff_hz: f64,
}

impl Default for Criterion {
    fn default() -> Self {
        Criterion {
            sample_hz: 10.0,
            significance: 0.001,
            min_reduction: 0.05,
            tether_arm_ft: Tether::DEFAULT_ARM_FT,
            tether_consistency: 0.3,
            skip_s: 2.0,
            estimate_tunnel_speed: true,
            tunnel_knot_spacing_s: 0.5,
            ambiguity_significance: 0.01,
            ambiguity_correlation: 0.75,
            unexplained_ratio: 0.6,
            bootstrap_draws: 200,
            noise_weight_refits: 2,
            ixz_state_cutoff_hz: 2.0,
        }
    }
}

impl Criterion {
    /// Every how many samples of a run at `rate_hz` the fit takes one.
    pub fn decimation(&self, rate_hz: f64) -> usize {
        ((rate_hz / self.sample_hz).round() as usize).max(1)
    }
}

/// One candidate's fit.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: Effect,
    /// Partial F statistic against the baseline (the score).
    pub score: f64,
    /// Its critical value: the F distribution's (1 - significance) quantile with p and
    /// (effective observations - p) degrees of freedom.
    pub threshold: f64,
    /// Observations after allowing for the residuals' serial correlation (of 6 n).
    pub effective_observations: f64,
    /// Share of the weighted residual sum of squares it removes.
    pub reduction: f64,
    /// Predicted squared error (weighted) with this effect: RSS/n + 2 sigma^2 p / n_eff,
    /// sigma^2 from the baseline, n_eff the effective observations; the acceptable candidate
    /// with the lowest names the effect.
    pub pse: f64,
    #[serde(serialize_with = "named_as_map")]
    pub parameters: Vec<(String, f64)>,
    /// Standard errors of the parameters: the weighted fit's residual variance over its
    /// effective degrees of freedom (effective observations less parameters) times
    /// (X' W X)^-1.
    #[serde(serialize_with = "named_as_map")]
    pub parameters_se: Vec<(String, f64)>,
    /// 95% intervals: the parameter -/+ Student's t (those degrees of freedom) times its
    /// standard error.
    #[serde(serialize_with = "named_as_map")]
    pub parameters_ci95: Vec<(String, [f64; 2])>,
    /// Why it cannot be the answer, if it cannot.
    pub rejected: Option<String>,
}

impl Candidate {
    /// Can it be the answer: not rejected, significant, and removing enough of the residual.
    pub fn accepted(&self, crit: &Criterion) -> bool {
        self.rejected.is_none()
            && self.score > self.threshold
            && self.reduction > crit.min_reduction
    }
}

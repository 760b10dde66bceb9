//! Discovery: from the residuals of a measured run against the model (measured minus model
//! coefficients, all six body axes), decide which effect of the catalog is missing, fit it, and
//! show the gap shrink.
//!
//! Every catalog effect is linear in its parameters near the model, so each gives a regressor
//! matrix over the six axes (`regressors`); all are fitted by weighted least squares to the
//! same residuals. The model and the regressors go through the reduction's low-pass first,
//! so that they are compared with the measured coefficients like with like. The criterion is
//! the partial F statistic of each effect against the baseline,
//! F = ((RSS0 - RSS1)/p) / (RSS1/(n_eff - p)), on samples decimated to 10 Hz, with n_eff the
//! observations left once the serial correlation of the residuals is allowed for (a held
//! pitot error, say, stays the same for a second); an effect is significant when F exceeds
//! the F distribution's quantile at the stated significance. Among the significant effects
//! that also remove a stated share of the residual, the one with the lowest predicted squared
//! error (as in stepwise regression for aircraft system identification) is named; with none,
//! `none`. Axis weights are 1 / (RMS of the axis' residual)^2, so each axis counts alike
//! whatever the size of its coefficient. A tether must explain CX and Cm with one force: when
//! the forces CX alone and Cm alone imply disagree, it is rejected.

//!
//! ```text
//! catalog (each effect: name, parameters, regressors, test, overlay, GPU parameters)
//!   -> regress (low-pass, weighted least squares, effective sample size, partial F,
//!      pitot errors projected off) -> criterion (the tunables; a candidate's fit)
//!   -> stack (the runs stacked; each candidate fitted alone,
//!      columns added, the named refitted under noise weights) -> select (test, name one;
//!      second: a second effect, stepwise, then the best pair) ->
//!   verdict (how sure: named, ambiguous, none, unexplained; the runner-up)
//!   -> report (report.json, report.md, effects.toml, plots)
//! ```
//!
//! Several records at once are a campaign (`campaign`): the same parts stacked, each effect
//! shared or per record, forward selection of up to four with a backward check, Newey-West
//! errors read with fixed-b critical values (`hac`), and one `campaign.md`, `report.json` and `effects.toml` for all (`campaign_report`).

pub mod campaign;
mod campaign_fit;
mod campaign_report;
pub mod catalog;
mod criterion;
pub mod hac;
pub mod regress;
pub mod report;
mod second;
pub mod select;
mod stack;
pub mod suggest;
pub mod verdict;
pub mod workflow;

pub use campaign::{Campaign, CampaignOptions};
pub use campaign_report::write_campaign;
pub use catalog::{Effect, Found, Scope};
pub use regress::effective_count;
pub use report::{Report, format_parameters, measured_spin, resimulate, write_report};
pub use select::{Candidate, Criterion, Discovery, discover, discover_runs};
pub use verdict::{RunnerUp, SecondEffect, Verdict};
pub use workflow::{
    BASELINES_TRIED, CampaignOutcome, DiscoverOutcome, DiscoverRequest, RunReport,
    campaign_with_baseline, discover_campaign_dirs, discover_dirs, discover_with_baseline,
    record_names, report_dirs,
};

//! The `spinx discover` workflow over run directories: where each report goes, the baseline
//! chosen with the discovery, and the reports written (`report`).

use crate::error::{Error, Result};
use crate::identify::measure::{ReduceOptions, Reduced, Run};
use crate::model::aero::AeroOptions;
use crate::model::blending::Method;
use crate::model::database::Database;

use super::report::{Report, write_report};
use super::select::{Criterion, Discovery};

/// Where the report of each run goes, refusing a run given twice (it would count twice):
/// `out` itself for one run; with several, one subdirectory of `out` per run named as its
/// run directory, with its position in front where two share a name; without `out`,
/// `RUN_DIR/discover`.
pub fn report_dirs(
    dirs: &[std::path::PathBuf],
    out: Option<&std::path::Path>,
) -> Result<Vec<std::path::PathBuf>> {
    let mut canon: Vec<std::path::PathBuf> = Vec::new();
    for dir in dirs {
        let c = dir
            .canonicalize()
            .map_err(|e| Error::Invalid(format!("{}: not a run directory: {e}", dir.display())))?;
        if let Some(i) = canon.iter().position(|x| *x == c) {
            return Err(Error::Invalid(format!(
                "{} and {} are the same run: give each run once",
                dirs[i].display(),
                dir.display()
            )));
        }
        canon.push(c);
    }
    let names: Vec<String> = canon
        .iter()
        .map(|c| {
            c.file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned())
        })
        .collect();
    Ok(dirs
        .iter()
        .enumerate()
        .map(|(i, dir)| match out {
            Some(o) if dirs.len() == 1 => o.to_path_buf(),
            Some(o) if names.iter().filter(|n| **n == names[i]).count() > 1 => {
                o.join(format!("{}-{}", i + 1, names[i]))
            }
            Some(o) => o.join(&names[i]),
            None => dir.join("discover"),
        })
        .collect())
}

/// `spinx discover` on one or more run directories.
#[derive(Debug, Clone)]
pub struct DiscoverRequest {
    /// The runs; with several, one effect with the same parameters must explain them all.
    pub run_dirs: Vec<std::path::PathBuf>,
    pub reduce: ReduceOptions,
    /// The database (`--db`, else the search of `database::locate`).
    pub db: Option<std::path::PathBuf>,
    /// The baseline (default: chosen with the discovery, [`discover_with_baseline`]).
    pub method: Option<Method>,
    /// Where the reports go (see [`report_dirs`]).
    pub out: Option<std::path::PathBuf>,
    pub criterion: Criterion,
}

/// One run's discovery and the report written for it.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub run_dir: std::path::PathBuf,
    /// The run's name (from its `run.toml`).
    pub name: String,
    pub out: std::path::PathBuf,
    pub discovery: Discovery,
    pub report: Report,
    /// How the record was read (columns ignored, say).
    pub notes: Vec<String>,
}

/// What `spinx discover` found and wrote.
#[derive(Debug, Clone)]
pub struct DiscoverOutcome {
    /// The baseline chosen with the discovery ([`discover_with_baseline`]) and its mean `match`
    /// RMS with its overlay (None when the request named the method).
    pub baseline: Option<(Method, f64)>,
    /// One per run, in order: the same effect, parameters and ranking.
    pub runs: Vec<RunReport>,
}

/// How many of the methods `match` ranks first are tried as the baseline with their
/// discoveries: 3.
pub const BASELINES_TRIED: usize = 3;

/// The baseline chosen with the discovery, not before it: each of the methods `match` ranks
/// first (up to [`BASELINES_TRIED`] of `Method::THESIS`) is the baseline of a discovery, and
/// the one whose `match` RMS with its own overlay is lowest is taken (an effect can make
/// another method match best alone, and then the method's difference passes for a second
/// effect). Returns the method, its `match` RMS (mean over the runs and axes) with the overlay,
/// and its discoveries.
pub fn discover_with_baseline(
    db: &Database,
    runs: &[(&Run, &[Reduced])],
    reduce: &ReduceOptions,
    crit: &Criterion,
) -> Result<(Method, f64, Vec<Discovery>)> {
    let ranked = crate::identify::matching::rank_methods(db, runs, &Method::THESIS)?;
    let mut best: Option<(Method, f64, Vec<Discovery>)> = None;
    let mut first_error = None;
    for &(method, _) in ranked.iter().take(BASELINES_TRIED) {
        // A baseline whose discovery fails (a fitted Ixz no rigid body has, say) is not the
        // one; only when all fail is that the answer.
        let found = match super::select::discover_runs(db, runs, method, reduce, crit) {
            Ok(f) => f,
            Err(e) => {
                first_error.get_or_insert(e);
                continue;
            }
        };
        let options = AeroOptions {
            method,
            ..AeroOptions::default()
        };
        let mut score = 0.0;
        for ((run, rows), d) in runs.iter().zip(&found) {
            let rms = crate::identify::matching::rms_with_effects(
                db,
                run,
                rows,
                options,
                &d.overlay,
                reduce,
                crit.skip_s,
            )?;
            score += rms.iter().sum::<f64>() / 6.0 / runs.len() as f64;
        }
        if best.as_ref().is_none_or(|b| score < b.1) {
            best = Some((method, score, found));
        }
    }
    match (best, first_error) {
        (Some(b), _) => Ok(b),
        (None, Some(e)) => Err(e),
        (None, None) => Err(Error::Invalid("no methods to choose from".into())),
    }
}

/// Loads and reduces every run, chooses the baseline, discovers the effect on all the runs
/// together and writes each run's report.
pub fn discover_dirs(req: &DiscoverRequest) -> Result<DiscoverOutcome> {
    let outs = report_dirs(&req.run_dirs, req.out.as_deref())?;
    let runs = req
        .run_dirs
        .iter()
        .map(|d| crate::identify::measure::load_reduced(d, &req.reduce))
        .collect::<Result<Vec<_>>>()?;
    let db = crate::model::database::load(req.db.as_deref())?;
    let pairs: Vec<(&Run, &[Reduced])> = runs.iter().map(|(r, rows)| (r, &rows[..])).collect();
    let crit = &req.criterion;
    let (baseline, found) = match req.method {
        Some(m) => (
            None,
            super::select::discover_runs(&db, &pairs, m, &req.reduce, crit)?,
        ),
        None => {
            let (m, score, found) = discover_with_baseline(&db, &pairs, &req.reduce, crit)?;
            (Some((m, score)), found)
        }
    };
    let mut out = Vec::with_capacity(runs.len());
    for ((((run, rows), d), dir), o) in runs.iter().zip(found).zip(&req.run_dirs).zip(outs) {
        let report = write_report(&o, &db, run, rows, &d, &req.reduce, crit)?;
        out.push(RunReport {
            run_dir: dir.clone(),
            name: run.info.name.clone(),
            out: o,
            discovery: d,
            report,
            notes: run.notes.clone(),
        });
    }
    Ok(DiscoverOutcome {
        baseline,
        runs: out,
    })
}

/// Each record's name in a campaign: its run directory's name; where two share one, every
/// record's position in front (the per-record tables of `effects.toml` are keyed by it, so
/// the names are distinct).
pub fn record_names(dirs: &[std::path::PathBuf]) -> Vec<String> {
    let base: Vec<String> = dirs
        .iter()
        .map(|d| {
            let c = d.canonicalize().unwrap_or_else(|_| d.clone());
            c.file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned())
        })
        .collect();
    let distinct = |v: &[String]| v.iter().enumerate().all(|(i, n)| !v[..i].contains(n));
    if distinct(&base) {
        return base;
    }
    // Two share a name: every record gets its position in front (`2-launch`). These are
    // distinct: the text before the first `-` is the position, and positions differ.
    base.iter()
        .enumerate()
        .map(|(i, n)| format!("{}-{n}", i + 1))
        .collect()
}

/// A campaign's baseline chosen with its discovery, as [`discover_with_baseline`] does for
/// single runs: of the methods `match` ranks first, the one whose mean `match` RMS with each
/// record's overlay is lowest. Returns the method, that RMS and the campaign.
pub fn campaign_with_baseline(
    db: &Database,
    runs: &[(&Run, &[Reduced])],
    names: &[String],
    reduce: &ReduceOptions,
    crit: &Criterion,
    opts: &super::campaign::CampaignOptions,
) -> Result<(Method, f64, super::campaign::Campaign)> {
    let ranked = crate::identify::matching::rank_methods(db, runs, &Method::THESIS)?;
    let mut best: Option<(Method, f64, super::campaign::Campaign)> = None;
    let mut first_error = None;
    for &(method, _) in ranked.iter().take(BASELINES_TRIED) {
        let c =
            match super::campaign::discover_campaign(db, runs, names, method, reduce, crit, opts) {
                Ok(c) => c,
                Err(e) => {
                    first_error.get_or_insert(e);
                    continue;
                }
            };
        let options = AeroOptions {
            method,
            ..AeroOptions::default()
        };
        let mut score = 0.0;
        for ((run, rows), overlay) in runs.iter().zip(&c.overlays) {
            let rms = crate::identify::matching::rms_with_effects(
                db,
                run,
                rows,
                options,
                overlay,
                reduce,
                crit.skip_s,
            )?;
            score += rms.iter().sum::<f64>() / 6.0 / runs.len() as f64;
        }
        if best.as_ref().is_none_or(|b| score < b.1) {
            best = Some((method, score, c));
        }
    }
    match (best, first_error) {
        (Some(b), _) => Ok(b),
        (None, Some(e)) => Err(e),
        (None, None) => Err(Error::Invalid("no methods to choose from".into())),
    }
}

/// What `spinx discover` found on a campaign and where it wrote it.
#[derive(Debug, Clone)]
pub struct CampaignOutcome {
    /// The baseline chosen with the discovery and its mean `match` RMS with the overlays
    /// (None when the request named the method).
    pub baseline: Option<(Method, f64)>,
    pub campaign: super::campaign::Campaign,
    /// The next records that would best tell apart what the campaign cannot (`--suggest`).
    pub suggestions: Vec<super::suggest::Suggestion>,
    pub out: std::path::PathBuf,
    /// How the records were read.
    pub notes: Vec<String>,
}

/// `spinx discover` on several records: loads and reduces them, chooses the baseline,
/// discovers the campaign's effects and writes `campaign.md`, `report.json` and
/// `effects.toml` into `out` (default: `campaign` beside the first record).
pub fn discover_campaign_dirs(
    req: &DiscoverRequest,
    opts: &super::campaign::CampaignOptions,
) -> Result<CampaignOutcome> {
    // Refuses a record given twice.
    report_dirs(&req.run_dirs, None)?;
    let names = record_names(&req.run_dirs);
    let out = req.out.clone().unwrap_or_else(|| {
        let first = req.run_dirs[0]
            .canonicalize()
            .unwrap_or(req.run_dirs[0].clone());
        first.parent().map_or_else(
            || std::path::PathBuf::from("campaign"),
            |p| p.join("campaign"),
        )
    });
    // The report must not land in a record (a record named `campaign`, or `--out` one of them).
    if let Ok(o) = out.canonicalize()
        && let Some(d) = req
            .run_dirs
            .iter()
            .find(|d| d.canonicalize().is_ok_and(|c| c == o))
    {
        return Err(Error::Invalid(format!(
            "{}: the campaign's report would be written into the record {}: give --out another \
             directory",
            out.display(),
            d.display()
        )));
    }
    let runs = req
        .run_dirs
        .iter()
        .map(|d| crate::identify::measure::load_reduced(d, &req.reduce))
        .collect::<Result<Vec<_>>>()?;
    let db = crate::model::database::load(req.db.as_deref())?;
    let pairs: Vec<(&Run, &[Reduced])> = runs.iter().map(|(r, rows)| (r, &rows[..])).collect();
    let crit = &req.criterion;
    let (baseline, campaign) = match req.method {
        Some(m) => (
            None,
            super::campaign::discover_campaign(&db, &pairs, &names, m, &req.reduce, crit, opts)?,
        ),
        None => {
            let (m, score, c) =
                campaign_with_baseline(&db, &pairs, &names, &req.reduce, crit, opts)?;
            (Some((m, score)), c)
        }
    };
    let notes = runs
        .iter()
        .zip(&names)
        .flat_map(|((r, _), n)| r.notes.iter().map(move |x| format!("{n}: {x}")))
        .collect();
    let suggestions = if opts.suggest > 0 {
        super::suggest::suggest(&db, &campaign, &pairs, crit, opts.suggest)?
    } else {
        Vec::new()
    };
    super::campaign_report::write_campaign(&out, &campaign, baseline, &req.run_dirs, &suggestions)?;
    Ok(CampaignOutcome {
        baseline,
        campaign,
        suggestions,
        out,
        notes,
    })
}

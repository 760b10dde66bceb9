//! `spinx verify --study SCENARIO`: f32 on the GPU against f64 on the CPU over a seeded sample
//! of a shipped study's runs: how often the two label a run alike, the confusion matrix, and
//! how far the means of the runs that agree part. `results/gpu-agreement.md` holds the table
//! for every study under `results/` (`scripts/gpu-agreement.sh`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::explore::execution::{Backend, Simulator};
use crate::explore::scenario::Scenario;
use crate::sim::ensemble::simulate_ensemble;
use crate::sim::run::{RunResult, RunSpec};
use crate::sim::spin::Mode;

/// One study's agreement.
#[derive(Debug, Clone)]
pub struct StudyAgreement {
    pub study: String,
    /// Runs sampled, and of them those whose label (mode and direction) agrees.
    pub runs: usize,
    pub alike: usize,
    /// (CPU mode, GPU mode) -> runs.
    pub confusion: BTreeMap<(Mode, Mode), usize>,
    /// Over the spins that agree: the largest |d mean alpha| (deg) and |d mean Omega b/2V|.
    pub max_d_alpha_deg: f64,
    pub max_d_rate_hat: f64,
    /// Why the study was not compared (it runs on the CPU path only), if it was not.
    pub cpu_only: Option<String>,
    /// Of the runs with a control schedule: how many, those whose input came on both, those
    /// of them that agree on `recovered`, and of those the largest |d turns| and how many are
    /// within [`TURNS_AGREE`].
    pub recovery: Option<RecoveryAgreement>,
}

/// Turns for recovery agree within this on the two backends (issue 27's twins).
pub const TURNS_AGREE: f64 = 0.05;

/// How the recoveries of a study's scheduled runs agree (see [`StudyAgreement::recovery`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RecoveryAgreement {
    pub runs: usize,
    pub with_input: usize,
    pub recovered_alike: usize,
    pub turns_within: usize,
    pub max_d_turns: f64,
}

/// `n` distinct indices below `len`, the same for the same seed (a partial Fisher-Yates
/// shuffle driven by splitmix64), in increasing order.
pub fn sample_indices(len: usize, n: usize, seed: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..len).collect();
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let n = n.min(len);
    for i in 0..n {
        let j = i + (next() % (len - i) as u64) as usize;
        idx.swap(i, j);
    }
    let mut out = idx[..n].to_vec();
    out.sort_unstable();
    out
}

/// A seeded sample of `runs` runs of the sweep `scenario`, each on the CPU and on the GPU.
pub fn study_agreement(scenario: &Path, runs: usize, seed: u64) -> Result<StudyAgreement> {
    let sc = Scenario::load(scenario)?;
    let Some(spec) = sc.sweep.as_ref() else {
        return Err(Error::Invalid(format!(
            "{}: no [sweep] section: --study takes a sweep scenario",
            scenario.display()
        )));
    };
    let plan = crate::explore::plan::plan(scenario, spec, sc.runs.clone())?;
    let db = crate::model::database::load(sc.db.as_deref())?;
    let mut specs: Vec<RunSpec> = sample_indices(plan.len(), runs, seed)
        .into_iter()
        .map(|i| plan.run(i).spec)
        .collect();
    let mut out = StudyAgreement {
        study: sc.name.clone(),
        runs: specs.len(),
        alike: 0,
        confusion: BTreeMap::new(),
        max_d_alpha_deg: 0.0,
        max_d_rate_hat: 0.0,
        cpu_only: None,
        recovery: None,
    };
    if let Err(e) =
        crate::explore::execution::select_for(crate::explore::execution::BackendChoice::Gpu, &specs)
    {
        out.cpu_only = Some(e.to_string());
        return Ok(out);
    }
    // Steady starts solved once, on the CPU, for both.
    specs.par_iter_mut().for_each(|s| {
        let _ = crate::steady::start::resolve_start(&db, s);
    });
    let ctx = crate::gpu::context()?;
    let cpu = simulate_ensemble(&db, &specs, 0)?;
    let backend = Backend::Gpu(ctx);
    let gpu = Simulator::new(&backend, &db)
        .simulate_without_fallback(&specs, crate::gpu::DEFAULT_STEPS_PER_DISPATCH)?;
    out.tally(&cpu, &gpu);
    let scheduled = specs.iter().filter(|s| !s.schedule.is_empty()).count();
    if scheduled > 0 {
        out.recovery.get_or_insert_with(Default::default).runs = scheduled;
    }
    Ok(out)
}

impl StudyAgreement {
    fn tally(&mut self, cpu: &[RunResult], gpu: &[RunResult]) {
        for (c, g) in cpu.iter().zip(gpu) {
            if let (Some(a), Some(b)) = (&c.recovery, &g.recovery) {
                let r = self.recovery.get_or_insert_with(Default::default);
                r.with_input += 1;
                if a.recovered == b.recovered {
                    r.recovered_alike += 1;
                    let d = (a.turns - b.turns).abs();
                    r.max_d_turns = r.max_d_turns.max(d);
                    r.turns_within += usize::from(d < TURNS_AGREE);
                }
            }
            let (c, g) = (&c.characteristics, &g.characteristics);
            *self.confusion.entry((c.mode, g.mode)).or_default() += 1;
            if c.mode != g.mode || c.direction != g.direction {
                continue;
            }
            self.alike += 1;
            if c.mode.is_spin() {
                let d = |a: Option<f64>, b: Option<f64>| match (a, b) {
                    (Some(a), Some(b)) => (a - b).abs(),
                    _ => 0.0,
                };
                self.max_d_alpha_deg = self
                    .max_d_alpha_deg
                    .max(d(c.mean_alpha_deg, g.mean_alpha_deg));
                self.max_d_rate_hat = self
                    .max_d_rate_hat
                    .max(d(c.mean_spin_rate_hat, g.mean_spin_rate_hat));
            }
        }
    }

    /// The runs that disagree as `cpu -> gpu: n` (empty when all agree).
    pub fn disagreements(&self) -> String {
        self.confusion
            .iter()
            .filter(|((c, g), _)| c != g)
            .map(|((c, g), n)| format!("{} -> {}: {n}", c.short(), g.short()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The Markdown header of [`StudyAgreement::row`].
    pub const HEADER: &'static str = "| study | runs | labels alike | largest \\|d mean alpha\\| \
         (deg) | largest \\|d mean Omega b/2V\\| | disagreements (cpu -> gpu) | recoveries: \
         recovered alike, turns within 0.05 |\n|---|---:|---:|---:|---:|---|---|";

    /// One Markdown row.
    pub fn row(&self) -> String {
        if let Some(why) = &self.cpu_only {
            return format!(
                "| {} | - | - | - | - | not compared: {why} | - |",
                self.study
            );
        }
        format!(
            "| {} | {} | {} ({:.1}%) | {:.3} | {:.5} | {} | {} |",
            self.study,
            self.runs,
            self.alike,
            100.0 * self.alike as f64 / self.runs.max(1) as f64,
            self.max_d_alpha_deg,
            self.max_d_rate_hat,
            match self.disagreements() {
                d if d.is_empty() => "none".to_owned(),
                d => d,
            },
            self.recovery_cell()
        )
    }

    /// The recoveries' agreement in a few words ("-" for a study without schedules).
    fn recovery_cell(&self) -> String {
        match &self.recovery {
            None => "-".to_owned(),
            Some(r) => format!(
                "{} of {} alike, {} within (largest {:.3}; {} of {} runs had their input on both)",
                r.recovered_alike,
                r.with_input,
                r.turns_within,
                r.max_d_turns,
                r.with_input,
                r.runs
            ),
        }
    }

    /// The report `spinx verify --study` prints: the row's figures and the confusion matrix.
    pub fn table(&self) -> String {
        let mut s = String::new();
        if let Some(why) = &self.cpu_only {
            let _ = writeln!(s, "{}: not compared: {why}", self.study);
            return s.trim_end().to_owned();
        }
        let _ = writeln!(
            s,
            "{}: {} of {} runs labelled alike (mode and direction); among the spins that agree, \
             mean alpha parts by at most {:.3} deg and mean Omega b/2V by {:.5}",
            self.study, self.alike, self.runs, self.max_d_alpha_deg, self.max_d_rate_hat
        );
        if self.recovery.is_some() {
            let _ = writeln!(
                s,
                "{}: recoveries: {} (turns within {TURNS_AGREE})",
                self.study,
                self.recovery_cell()
            );
        }
        let modes: Vec<Mode> = Mode::ALL
            .into_iter()
            .filter(|m| self.confusion.keys().any(|(c, g)| c == m || g == m))
            .collect();
        let _ = write!(s, "{:>10}", "cpu \\ gpu");
        for m in &modes {
            let _ = write!(s, " {:>8}", m.short());
        }
        let _ = writeln!(s);
        for c in &modes {
            let _ = write!(s, "{:>10}", c.short());
            for g in &modes {
                let n = self.confusion.get(&(*c, *g)).copied().unwrap_or(0);
                let _ = write!(s, " {n:>8}");
            }
            let _ = writeln!(s);
        }
        s.trim_end().to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_distinct_sorted_and_seeded() {
        let a = sample_indices(100, 10, 7);
        assert_eq!(a.len(), 10);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(a, sample_indices(100, 10, 7));
        assert_ne!(a, sample_indices(100, 10, 8));
        assert_eq!(sample_indices(5, 10, 1), vec![0, 1, 2, 3, 4]);
    }
}

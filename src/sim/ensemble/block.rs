//! L runs in flight: a block of lanes, its step compiled per instruction set, and a worker
//! that refills a lane as its run ends.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::Result;
use crate::model::aero::AeroModel;

use crate::model::aero_lanes::{CellHints, LaneModels, lane_compatible};
use crate::model::database::Database;
use crate::sim::dynamics::State;
use crate::sim::ensemble::step::{
    LaneBody, LaneState, Observed, derivative_lanes, observe, rk4_lanes,
};
use crate::sim::ensemble::{Job, Kernel, cpu_features, scalar};
use crate::sim::run::{RunResult, RunSpec, RunTrack};
use crate::sim::spin::Sample;

/// A lane's run: its job and its bookkeeping (None once it ended).
struct Lane {
    job: Job,
    track: Option<RunTrack>,
    /// A run with a control schedule flies its spin phase in the lane
    /// (`scheduled::spin_phase`), and this holds its input's step if known: the rest follows
    /// on the scalar path once the lane's run ends (`scheduled::after_spin`).
    scheduled: Option<Option<usize>>,
}

/// What a lane flies of `spec`: the spec itself, or a scheduled run's spin phase (and its
/// input's step); `None` where the lanes cannot take it (an `after_turns` input needs a first
/// pass, and a run of no steps has nothing to fly).
fn lane_run(spec: &RunSpec) -> Option<(std::borrow::Cow<'_, RunSpec>, Option<Option<usize>>)> {
    let (run, scheduled) = if spec.schedule.is_empty() {
        (std::borrow::Cow::Borrowed(spec), None)
    } else if spec.check_inputs().is_err() {
        // A bad schedule (a spec built in code) is refused by the scalar path, naming its field.
        return None;
    } else {
        let (spin, k_in) = crate::sim::scheduled::spin_phase(spec)?;
        (std::borrow::Cow::Owned(spin), Some(k_in))
    };
    (run.steps() > 0).then_some((run, scheduled))
}

/// L lanes in flight.
pub struct Block<const L: usize> {
    lanes: Vec<Lane>,
    state: LaneState<L>,
    body: LaneBody<L>,
    /// Whether any lane wants the next step's sample, and what the last step observed.
    sampling: bool,
    observed: Option<Observed<L>>,
    /// Each lane's last cells, where the next step's searches start.
    hints: CellHints<L>,
}

impl<const L: usize> Block<L> {
    /// A block of idle lanes, each a copy of `template` started at `s0` (an idle lane steps
    /// on and is ignored until [`Block::load`] gives it a run).
    fn new(template: &Job, s0: &State) -> Self {
        let lanes = (0..L)
            .map(|_| Lane {
                job: Job {
                    id: template.id,
                    model: template.model.clone(),
                    spec: template.spec.clone(),
                },
                track: None,
                scheduled: None,
            })
            .collect();
        Block {
            lanes,
            state: LaneState::splat(s0),
            body: LaneBody::splat(&template.model, &template.spec),
            sampling: false,
            observed: None,
            hints: CellHints::new(),
        }
    }

    /// Puts `job` (started at `s0`) into lane `l`: the run, or its spin phase (the feed gives
    /// the lanes only runs [`lane_run`] takes).
    fn load(&mut self, l: usize, job: Job, s0: &State) {
        self.body.set(l, &job.model, &job.spec);
        self.state.set(l, s0);
        let (track, scheduled) = match lane_run(&job.spec) {
            Some((run, scheduled)) => (RunTrack::new(&run, s0, 0), scheduled),
            None => (RunTrack::new(&job.spec, s0, 0), None),
        };
        self.lanes[l] = Lane {
            job,
            track: Some(track),
            scheduled,
        };
    }

    fn models(&self) -> [&AeroModel; L] {
        let mut m = [&self.lanes[0].job.model; L];
        for (l, x) in m.iter_mut().enumerate() {
            *x = &self.lanes[l].job.model;
        }
        m
    }

    /// One RK4 step of every lane with `kernel`'s instructions.
    pub fn step(&mut self, kernel: Kernel) {
        let (state, observed) = step_lanes(
            kernel,
            self.models(),
            &self.hints,
            &self.body,
            &self.state,
            self.sampling,
        );
        self.state = state;
        self.observed = Some(observed);
    }
}

/// One RK4 step of the lanes `s`, each with its model and body, with `kernel`'s instructions
/// (the scalar build of the derivative on a CPU without them), and what the step observed
/// (its sample when `sampling`).
pub(super) fn step_lanes<const L: usize>(
    kernel: Kernel,
    models: [&AeroModel; L],
    hints: &CellHints<L>,
    body: &LaneBody<L>,
    s: &LaneState<L>,
    sampling: bool,
) -> (LaneState<L>, Observed<L>) {
    #[cfg(target_arch = "x86_64")]
    {
        let (avx2, avx512) = cpu_features();
        if kernel == Kernel::Avx2x4 && avx2 {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            return unsafe { step_avx2(models, hints, body, s, sampling) };
        }
        if kernel == Kernel::Avx512x8 && avx512 {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { step_avx512(models, hints, body, s, sampling) };
        }
    }
    let _ = kernel;
    let models = LaneModels::new(models, hints);
    let n = rk4_lanes(body, s, |s| derivative_lanes(body, &models, s));
    let o = observe(body, &n, sampling);
    (n, o)
}

// The per-instruction-set copies of the hot loops. Each is a `#[target_feature]` function
// that calls `#[inline(always)]` code directly: code reached through a closure or a call
// LLVM does not inline is compiled for the baseline CPU, without the vector instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_avx2<const L: usize>(
    models: [&AeroModel; L],
    hints: &CellHints<L>,
    body: &LaneBody<L>,
    s: &LaneState<L>,
    sampling: bool,
) -> (LaneState<L>, Observed<L>) {
    let models = LaneModels::new(models, hints);
    let n = rk4_lanes(body, s, |s| derivative_avx2(body, &models, s));
    let o = observe(body, &n, sampling);
    (n, o)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn derivative_avx2<const L: usize>(
    body: &LaneBody<L>,
    models: &LaneModels<L>,
    s: &LaneState<L>,
) -> LaneState<L> {
    derivative_lanes(body, models, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn step_avx512<const L: usize>(
    models: [&AeroModel; L],
    hints: &CellHints<L>,
    body: &LaneBody<L>,
    s: &LaneState<L>,
    sampling: bool,
) -> (LaneState<L>, Observed<L>) {
    let models = LaneModels::new(models, hints);
    let n = rk4_lanes(body, s, |s| derivative_avx512(body, &models, s));
    let o = observe(body, &n, sampling);
    (n, o)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline(never)]
fn derivative_avx512<const L: usize>(
    body: &LaneBody<L>,
    models: &LaneModels<L>,
    s: &LaneState<L>,
) -> LaneState<L> {
    derivative_lanes(body, models, s)
}

/// At most this many runs wait in a worker for a block of other options; past it the block
/// drains and the next one takes them.
const MAX_DEFERRED: usize = 256;

/// One worker: takes jobs from `next` until it is empty, runs them in blocks of L lanes with
/// `kernel` and hands each result to `done` as its run ends (in the order they end).
pub(super) fn worker<const L: usize>(
    kernel: Kernel,
    db: &Database,
    next: &mut dyn FnMut() -> Option<Result<Job>>,
    done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
) -> Result<()> {
    let mut feed = Feed {
        db,
        next,
        deferred: VecDeque::new(),
        source_empty: false,
    };
    // (lane-steps stepped, lane-steps of a run), added to the process's count at the end.
    let mut occupancy = (0u64, 0u64);
    let r = worker_loop::<L>(kernel, &mut feed, done, &mut occupancy);
    LANE_STEPS.0.fetch_add(occupancy.0, Ordering::Relaxed);
    LANE_STEPS.1.fetch_add(occupancy.1, Ordering::Relaxed);
    r
}

/// Lane-steps the SIMD blocks of this process have stepped, and those that advanced a run
/// (the rest stepped an idle lane): their ratio is the CPU lanes' occupancy.
static LANE_STEPS: (AtomicU64, AtomicU64) = (AtomicU64::new(0), AtomicU64::new(0));

/// (lane-steps stepped, lane-steps that advanced a run) by the SIMD blocks so far.
pub fn lane_steps() -> (u64, u64) {
    (
        LANE_STEPS.0.load(Ordering::Relaxed),
        LANE_STEPS.1.load(Ordering::Relaxed),
    )
}

fn worker_loop<const L: usize>(
    kernel: Kernel,
    feed: &mut Feed<'_>,
    done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
    occupancy: &mut (u64, u64),
) -> Result<()> {
    while let Some((first, s0)) = feed.take(None, done)? {
        let mut block = Block::<L>::new(&first, &s0);
        block.load(0, first, &s0);
        let mut filling = true;
        for l in 1..L {
            match feed.take(Some(&block.lanes[0].job.model), done)? {
                Some((job, s0)) => block.load(l, job, &s0),
                None => {
                    filling = false;
                    break;
                }
            }
        }
        // Step until every lane's run has ended; a lane whose run ends takes the next one.
        while block.lanes.iter().any(|lane| lane.track.is_some()) {
            occupancy.0 += L as u64;
            occupancy.1 += block.lanes.iter().filter(|x| x.track.is_some()).count() as u64;
            block.sampling = block
                .lanes
                .iter()
                .any(|x| x.track.as_ref().is_some_and(RunTrack::wants_sample));
            block.step(kernel);
            let o = block.observed.expect("a step observes");
            for l in 0..L {
                let Some(track) = block.lanes[l].track.as_mut() else {
                    continue;
                };
                let sample = |t| Sample {
                    t,
                    alpha_deg: o.alpha_deg.0[l],
                    beta_deg: o.beta_deg.0[l],
                    spin_rate_hat: o.spin_rate_hat.0[l],
                    v_fps: o.v_fps.0[l],
                    vertical_rate: o.vertical_rate.0[l],
                };
                let s = block.state.get(l);
                let Some(result) = track.after_step_with(&s, o.flagged.get(l), sample) else {
                    continue;
                };
                block.lanes[l].track = None;
                let job = &block.lanes[l].job;
                // A scheduled run's spin phase has ended: its input and recovery follow.
                let result = match block.lanes[l].scheduled {
                    Some(k_in) => crate::sim::scheduled::after_spin(
                        feed.db,
                        &job.spec,
                        job.model.clone(),
                        result,
                        k_in,
                        0,
                    )?,
                    None => result,
                };
                done(job, result)?;
                if filling {
                    // Every lane's model fits the first one's, so lane l's still stands for
                    // the block.
                    match feed.take(Some(&block.lanes[l].job.model), done)? {
                        Some((job, s0)) => block.load(l, job, &s0),
                        None => filling = false,
                    }
                }
            }
        }
    }
    Ok(())
}

/// A worker's supply of runs: the shared source, and the runs it took that did not fit the
/// block in flight (other options), kept for the next block.
struct Feed<'a> {
    db: &'a Database,
    next: &'a mut dyn FnMut() -> Option<Result<Job>>,
    deferred: VecDeque<Job>,
    source_empty: bool,
}

impl Feed<'_> {
    /// The next run a lane of the block keyed by `block` can take, with its start; `None`
    /// when there is none (the source is empty, or too many runs wait for another block).
    /// Runs the lanes never take run on the scalar path on the way.
    fn take(
        &mut self,
        block: Option<&AeroModel>,
        done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
    ) -> Result<Option<(Job, State)>> {
        let fits = |j: &Job| block.is_none_or(|b| lane_compatible(b, &j.model));
        if let Some(i) = self.deferred.iter().position(fits) {
            let job = self.deferred.remove(i).expect("index found");
            let s0 = job
                .spec
                .initial
                .state()
                .expect("deferred runs have a start");
            return Ok(Some((job, s0)));
        }
        while !self.source_empty && self.deferred.len() < MAX_DEFERRED {
            let Some(job) = (self.next)() else {
                self.source_empty = true;
                break;
            };
            let job = job?;
            match job.spec.initial.state() {
                Some(s0) if job.model.is_folded() && lane_run(&job.spec).is_some() => {
                    if fits(&job) {
                        return Ok(Some((job, s0)));
                    }
                    self.deferred.push_back(job);
                }
                _ => {
                    let r = scalar(self.db, &job)?;
                    done(&job, r)?
                }
            }
        }
        Ok(None)
    }
}

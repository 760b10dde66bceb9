//! The run queue: a call's runs wait on the device, each lane takes the next as its run ends
//! (`integrate` in `shaders/kernels.wgsl`), and the host looks at the counters every
//! [`CHUNK`] dispatches; what it cost comes back as [`StreamStats`].

use super::pack::*;
use super::pack_runs::*;
use super::{GpuContext, GpuError, GpuTables, MAX_STEPS_PER_DISPATCH, workgroup_size};
use crate::sim::run::{RunResult, RunSpec};
use crate::sim::schedule::Trigger;
use crate::sim::spin::{SpinAccumulator, SpinCharacteristics};

/// Lanes in flight at most by default: 65,536, what a data-centre GPU needs resident to be
/// busy (`--gpu-lanes` sets another; the adapter's buffer limits may allow fewer).
pub const DEFAULT_LANES: usize = 65_536;

/// The kernel keeps a run's step count and each lane's run index in f32 state columns, exact
/// to 2^24: a run of more steps (31 hours at 150 Hz), or a call of more runs, is refused.
pub const MAX_GPU_STEPS: usize = 1 << 24;

/// Dispatches between two looks at the run queue's counters (8 bytes and a bit per workgroup
/// and dispatch read back, one wait): 16 dispatches of 150 steps are 16 simulated seconds.
pub const CHUNK: usize = 16;

/// What a call of the integration cost: the figures `spinx bench --sweep` reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StreamStats {
    pub runs: usize,
    /// Lanes in flight (the largest of the calls).
    pub lanes: usize,
    /// Dispatches submitted, and those in which some lane had a run to step.
    pub dispatches: usize,
    pub busy_dispatches: usize,
    /// The runs' RK4 steps (useful lane-steps), and lanes x steps over the busy dispatches.
    pub useful_lane_steps: u64,
    pub dispatched_lane_steps: u64,
    /// Lanes x steps over the workgroups that had work, dispatch by dispatch: what a GPU
    /// whose every slot is taken spends (a workgroup with no run returns at once).
    pub busy_group_lane_steps: u64,
    /// Bytes written to and read back from the device, tables aside (uploaded once).
    pub bytes_up: u64,
    pub bytes_down: u64,
}

impl StreamStats {
    /// Useful lane-steps over dispatched lane-steps (1 where nothing was dispatched).
    pub fn occupancy(&self) -> f64 {
        if self.dispatched_lane_steps == 0 {
            1.0
        } else {
            self.useful_lane_steps as f64 / self.dispatched_lane_steps as f64
        }
    }

    /// Useful lane-steps over the lane-steps of the workgroups that had work (1 where nothing
    /// was dispatched).
    pub fn group_occupancy(&self) -> f64 {
        if self.busy_group_lane_steps == 0 {
            1.0
        } else {
            self.useful_lane_steps as f64 / self.busy_group_lane_steps as f64
        }
    }

    pub fn add(&mut self, o: &StreamStats) {
        self.runs += o.runs;
        self.lanes = self.lanes.max(o.lanes);
        self.dispatches += o.dispatches;
        self.busy_dispatches += o.busy_dispatches;
        self.useful_lane_steps += o.useful_lane_steps;
        self.dispatched_lane_steps += o.dispatched_lane_steps;
        self.busy_group_lane_steps += o.busy_group_lane_steps;
        self.bytes_up += o.bytes_up;
        self.bytes_down += o.bytes_down;
    }
}

impl GpuContext {
    /// Simulates `specs` (all on the database of `tables`) and returns their results, in
    /// order, with as many lanes in flight as the device holds (at most [`DEFAULT_LANES`]).
    pub fn simulate(
        &self,
        tables: &GpuTables,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
    ) -> Result<Vec<RunResult>, GpuError> {
        self.simulate_counted(tables, specs, steps_per_dispatch, DEFAULT_LANES)
            .map(|(r, _)| r)
    }

    /// As [`GpuContext::simulate`], with at most `lanes` runs in flight, and what it cost.
    /// Large ensembles are split into calls within the buffer limits.
    pub fn simulate_counted(
        &self,
        tables: &GpuTables,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
        lanes: usize,
    ) -> Result<(Vec<RunResult>, StreamStats), GpuError> {
        self.simulate_watched(tables, specs, steps_per_dispatch, lanes, &mut |_| {})
    }

    /// As [`GpuContext::simulate_counted`], telling `finished` how many more runs have ended
    /// each time the host looks at the queue (every [`CHUNK`] dispatches): a sweep's progress.
    pub fn simulate_watched(
        &self,
        tables: &GpuTables,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
        lanes: usize,
        finished: &mut dyn FnMut(usize),
    ) -> Result<(Vec<RunResult>, StreamStats), GpuError> {
        let mut stats = StreamStats::default();
        let spd = steps_per_dispatch.clamp(1, MAX_STEPS_PER_DISPATCH);
        let mut run = |specs: &[RunSpec], finished: &mut dyn FnMut(usize)| {
            let mut out = Vec::with_capacity(specs.len());
            for call in specs.chunks(self.max_batch()) {
                let (r, s) = self.simulate_call(tables, call, spd, lanes, finished)?;
                out.extend(r);
                stats.add(&s);
            }
            Ok::<_, GpuError>(out)
        };
        // Runs whose input comes after a number of turns: a first pass finds the step at which
        // the turns come up (as `scheduled::simulate_scheduled` does on the CPU), and each is
        // then flown as a run timed at that step. One that never turns so far (or diverges
        // first) is its first pass: the whole run, with no input.
        let by_turns: Vec<usize> = (0..specs.len())
            .filter(|&i| {
                specs[i]
                    .schedule
                    .entries
                    .first()
                    .is_some_and(|e| matches!(e.trigger, Trigger::AfterTurns(_)))
            })
            .collect();
        if by_turns.is_empty() {
            let out = run(specs, finished)?;
            return Ok((out, stats));
        }
        let probes: Vec<RunSpec> = by_turns.iter().map(|&i| specs[i].clone()).collect();
        let first = run(&probes, &mut |_| {})?;
        let mut timed = specs.to_vec();
        let mut whole = Vec::new();
        for ((&i, probe), r) in by_turns.iter().zip(&probes).zip(first) {
            if r.divergence.is_none() && r.steps < probe.steps() {
                timed[i].schedule.entries[0].trigger = Trigger::AfterS(r.steps as f64 * probe.dt_s);
            } else {
                whole.push((i, r));
            }
        }
        let keep: Vec<bool> = (0..specs.len())
            .map(|i| !whole.iter().any(|(j, _)| *j == i))
            .collect();
        let flown: Vec<RunSpec> = timed
            .into_iter()
            .zip(&keep)
            .filter_map(|(s, k)| k.then_some(s))
            .collect();
        finished(whole.len());
        let mut rest = run(&flown, finished)?.into_iter();
        let mut whole = whole.into_iter().peekable();
        let out = (0..specs.len())
            .map(|i| match whole.peek() {
                Some((j, _)) if *j == i => whole.next().expect("peeked").1,
                _ => rest.next().expect("one result per run flown"),
            })
            .collect();
        Ok((out, stats))
    }

    /// One call: every run of `specs` queued on the device, `lanes` of them in flight, each
    /// lane taking the next as its run ends; dispatches in chunks until every run is done.
    fn simulate_call(
        &self,
        tables: &GpuTables,
        specs: &[RunSpec],
        spd: u32,
        lanes: usize,
        finished: &mut dyn FnMut(usize),
    ) -> Result<(Vec<RunResult>, StreamStats), GpuError> {
        let n = specs.len();
        if n == 0 {
            return Ok((Vec::new(), StreamStats::default()));
        }
        // The kernel counts steps and runs in f32 columns, exact below 2^24.
        if let Some(s) = specs.iter().find(|s| kernel_steps(s) >= MAX_GPU_STEPS) {
            return Err(GpuError(format!(
                "{}: {} steps, more than the GPU kernel counts ({MAX_GPU_STEPS}): use \
                 --backend cpu",
                s.name,
                kernel_steps(s)
            )));
        }
        // A spec built in code, not read from a scenario, is checked here, as the CPU path
        // checks it.
        if let Some((s, (field, why))) = specs
            .iter()
            .filter(|s| !s.schedule.is_empty())
            .find_map(|s| s.check_inputs().err().map(|e| (s, e)))
        {
            return Err(GpuError(format!("{}: {field}: {why}", s.name)));
        }
        if let Some((s, why)) = specs
            .iter()
            .find_map(|s| gpu_schedule_refusal(s).map(|w| (s, w)))
        {
            return Err(GpuError(format!(
                "{}: {why} runs on the CPU path only: use --backend cpu",
                s.name
            )));
        }
        let scheduled = specs.iter().any(|s| !s.schedule.is_empty());
        let settled = specs.iter().any(settles);
        let block_cap = block_capacity(specs);
        // One lane's ring of settle blocks must fit a binding.
        if settled && block_cap as usize * B_COUNT * 4 > self.max_binding() {
            return Err(GpuError(format!(
                "settle.max_blocks = {block_cap} keeps more blocks per run than {} holds for \
                 one lane ({} bytes): use a smaller settle.max_blocks, or --backend cpu",
                self.adapter.name,
                self.max_binding()
            )));
        }
        let lanes = lanes.clamp(1, self.max_lanes(block_cap)).min(n);
        let params = pack_params(specs, tables.moment_ref_pct, &tables.full);
        let init = pack_initial_states(specs);
        let usage = wgpu::BufferUsages::empty();
        let params_buf = self.storage("params", bytemuck::cast_slice(&params), usage);
        let init_buf = self.storage("init", bytemuck::cast_slice(&init), usage);
        // Only a scheduled run writes the recovery columns (R_REC..).
        let results_bytes = if scheduled { R_COUNT } else { R_REC } * n * 4;
        let results_buf = self.zeroed("results", results_bytes, wgpu::BufferUsages::COPY_SRC);
        // Zeroed lanes hold no run (S_RUN = 0): each takes its first from the queue.
        let state_buf = self.zeroed("state", S_COUNT * lanes * 4, usage);
        let blocks_bytes = if settled {
            block_cap as usize * B_COUNT * lanes * 4
        } else {
            0
        };
        let blocks_buf = self.zeroed("blocks", blocks_bytes, usage);
        // Dispatches between two looks at the counters: at most CHUNK, and no more than the
        // longest run needs.
        let longest = specs.iter().map(kernel_steps).max().unwrap_or(0);
        let chunk = longest.div_ceil(spd as usize).clamp(1, CHUNK);
        let wg = workgroup_size() as usize;
        let groups = lanes.div_ceil(wg);
        let busy_words = groups.div_ceil(32);
        let counters_bytes = (C_BUSY + chunk * busy_words) * 4;
        let counters_buf = self.zeroed(
            "counters",
            counters_bytes,
            wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        );
        let binds: Vec<wgpu::BindGroup> = (0..chunk)
            .map(|slot| {
                let d = DispatchDesc {
                    lanes: lanes as u32,
                    runs: n as u32,
                    step_count: spd,
                    slot: slot as u32,
                    block_cap,
                    busy_words: busy_words as u32,
                    pad: [0; 2],
                };
                let uniform = self.dispatch_uniform(&d);
                self.bind_group(
                    tables,
                    &[
                        &params_buf,
                        &state_buf,
                        &uniform,
                        &init_buf,
                        &results_buf,
                        &blocks_buf,
                        &counters_buf,
                    ],
                )
            })
            .collect();
        let mut stats = StreamStats {
            runs: n,
            lanes,
            bytes_up: (params.len() + init.len()) as u64 * 4,
            ..Default::default()
        };
        // No run takes more dispatches than its steps (and one to begin) over the steps per
        // dispatch, even alone on one lane: past that the device has stopped making progress.
        let bound =
            specs.iter().map(|s| kernel_steps(s) + 2).sum::<usize>() / spd as usize + chunk + 1;
        let mut reported = 0;
        loop {
            for bind in &binds {
                self.dispatch(&self.integrate, bind, lanes);
            }
            stats.dispatches += chunk;
            let c: Vec<u32> =
                bytemuck::pod_collect_to_vec(&self.read_back(&counters_buf, counters_bytes)?);
            stats.bytes_down += counters_bytes as u64;
            for bits in c[C_BUSY..].chunks(busy_words) {
                if bits.iter().any(|&b| b != 0) {
                    stats.busy_dispatches += 1;
                }
                // The lanes of each workgroup that had work (the last may be short).
                for g in (0..groups).filter(|g| bits[g / 32] >> (g % 32) & 1 != 0) {
                    stats.busy_group_lane_steps += (wg.min(lanes - g * wg) as u64) * u64::from(spd);
                }
            }
            let now = (c[C_DONE] as usize).min(n);
            finished(now - reported);
            reported = now;
            if now >= n {
                break;
            }
            if stats.dispatches > bound {
                return Err(GpuError(format!(
                    "{}: {} of {n} runs done after {} dispatches: the kernel stopped making \
                     progress",
                    self.adapter.name, c[C_DONE], stats.dispatches
                )));
            }
            let clear = vec![0u32; chunk * busy_words];
            self.queue.write_buffer(
                &counters_buf,
                (C_BUSY * 4) as u64,
                bytemuck::cast_slice(&clear),
            );
            stats.bytes_up += (clear.len() * 4) as u64;
        }
        let buf: Vec<f32> =
            bytemuck::pod_collect_to_vec(&self.read_back(&results_buf, results_bytes)?);
        stats.bytes_down += results_bytes as u64;
        stats.dispatched_lane_steps = (stats.busy_dispatches * lanes) as u64 * u64::from(spd);
        let results: Vec<RunResult> = (0..n)
            .map(|i| {
                let spec = &specs[i];
                let g = |k: usize| column(&buf, n, i, k);
                let steps = g(R_STEPS) as usize;
                let final_state = state_of(&buf, n, i, R_STATE);
                let status = g(R_STATUS) as u32;
                // Only a run flown with its schedule has recovery columns (an after_turns run's
                // first pass has none).
                if flown_scheduled(spec).is_some() && g(R_REC + REC_K_IN) >= 0.0 {
                    return recovery_result(spec, &tables.full, &buf, n, i);
                }
                if matches!(status, END_NON_FINITE | END_SPEED | END_RATE) {
                    return RunResult {
                        characteristics: SpinCharacteristics::divergent(),
                        final_state,
                        steps,
                        history: Vec::new(),
                        divergence: Some(format!(
                            "{} at t = {:.2} s",
                            divergence_reason(spec, status),
                            steps as f64 * spec.dt_s
                        )),
                        recovery: None,
                    };
                }
                // END_DURATION: the window's accumulator; END_SETTLED: the decided stretch's.
                let raw = raw_accumulator(&buf, n, i, R_ACC);
                RunResult {
                    characteristics: SpinAccumulator::from_raw(&raw).finish(&spec.thresholds),
                    final_state,
                    steps,
                    history: Vec::new(),
                    divergence: None,
                    recovery: None,
                }
            })
            .collect();
        stats.useful_lane_steps = results.iter().map(|r| r.steps as u64).sum();
        Ok((results, stats))
    }
}

/// Why a run ended divergent, from its status (`END_*`).
fn divergence_reason(spec: &RunSpec, status: u32) -> String {
    match status {
        END_NON_FINITE => "a state became non-finite".to_owned(),
        END_SPEED => format!("airspeed exceeds {} ft/s", spec.thresholds.max_speed_fps),
        _ => format!(
            "angular rate exceeds {} rad/s",
            spec.thresholds.max_rate_rad_s
        ),
    }
}

/// The result of run i, scheduled and past its input: the spin's characteristics (the window
/// before the input, or its settled stretch), then its recovery, finished from the kernel's
/// track as the CPU finishes its own (`RecoveryTrack::finish`), with the controls replayed
/// from the steps the entries took effect at.
fn recovery_result(
    spec: &RunSpec,
    full: &crate::sim::schedule::FullDeflections,
    buf: &[f32],
    n: usize,
    i: usize,
) -> RunResult {
    use crate::sim::recovery::{RawTrack, RecoveryTrack};
    let g = |k: usize| column(buf, n, i, k);
    let r = |k: usize| g(R_REC + k);
    let steps = g(R_STEPS) as usize;
    let status = g(R_STATUS) as u32;
    let dt = spec.dt_s;
    let k_in = r(REC_K_IN) as usize;
    let right = r(REC_SENSE) > 0.0;
    let mark = |base: usize| (r(base) >= 0.0).then(|| (r(base) as usize, r(base + 1), r(base + 2)));
    let raw = RawTrack {
        n: r(REC_N) as usize,
        last_rate: r(REC_LAST_RATE),
        integral_deg: r(REC_INTEGRAL),
        z: r(REC_Z),
        candidate: mark(REC_CAND),
        recovered: mark(REC_DONE),
        extrapolated: r(REC_EXTRAP) as usize,
        win_n: r(REC_WIN) as usize,
        win_rate: r(REC_WIN + 1),
        win_alpha: r(REC_WIN + 2),
        win_max_alpha: r(REC_WIN + 3),
    };
    let track =
        RecoveryTrack::from_raw(spec.recovery, dt, right, k_in as f64 * dt, r(REC_Z_IN), raw);
    let entries = spec.schedule.entries.len();
    let applied: Vec<Option<usize>> = (0..entries)
        .map(|e| (r(REC_APPLIED + e) >= 0.0).then(|| r(REC_APPLIED + e) as usize))
        .collect();
    let (input, held) = crate::sim::scheduled::controls_held(spec, full, right, &applied, steps);
    let diverged = matches!(status, END_NON_FINITE | END_SPEED | END_RATE);
    let first = &spec.schedule.entries[0];
    let mut outcome = track.finish(first.describe(), input, diverged);
    outcome.controls = held;
    let raw_acc = raw_accumulator(buf, n, i, R_ACC);
    RunResult {
        characteristics: SpinAccumulator::from_raw(&raw_acc).finish(&spec.thresholds),
        final_state: state_of(buf, n, i, R_STATE),
        steps,
        history: Vec::new(),
        divergence: diverged.then(|| {
            format!(
                "{} at t = {:.2} s, after the recovery input",
                divergence_reason(spec, status),
                steps as f64 * dt
            )
        }),
        recovery: Some(outcome),
    }
}

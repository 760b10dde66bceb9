//! The GPU path: thousands of trajectories at once, one invocation each, in WGSL compute
//! shaders (`shaders/*.wgsl`) through wgpu. The CPU path (`sim`) is the f64 reference it is
//! verified against (`spinx verify`, `tests/gpu.rs`).
//!
//! One device and pipeline per process ([`context`]); tables cross to the device once per
//! database ([`GpuTables`]); the integration runs in dispatches of a bounded number of steps
//! with the state kept on the device, and only the statistics come back.

pub mod pack;
pub mod prelude;
pub mod verify;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use wgpu::util::DeviceExt;

use crate::model::database::Database;
use crate::sim::run::{RunResult, RunSpec};
use crate::sim::settle::Stop;
use crate::sim::spin::{SpinAccumulator, SpinCharacteristics};
use pack::*;

/// Invocations per workgroup by default (the `WORKGROUP_SIZE` of the kernels); override with
/// `$SPINX_WORKGROUP_SIZE` (a power of two, 1 to 1024) to measure others.
pub const DEFAULT_WORKGROUP_SIZE: u32 = 64;

/// The workgroup size in force for this process.
pub fn workgroup_size() -> u32 {
    static WG: OnceLock<u32> = OnceLock::new();
    *WG.get_or_init(|| {
        std::env::var("SPINX_WORKGROUP_SIZE")
            .ok()
            .and_then(|v| v.parse::<u32>().ok())
            .filter(|v| v.is_power_of_two() && *v <= 1024)
            .unwrap_or(DEFAULT_WORKGROUP_SIZE)
    })
}

/// RK4 steps per dispatch by default: one simulated second. Far below lavapipe's silent limit
/// of 65535 loop iterations per invocation per dispatch (the kernel loops once per step), and
/// short enough for any display watchdog.
pub const DEFAULT_STEPS_PER_DISPATCH: u32 = 150;

/// The most RK4 steps one dispatch may take: the kernel loops five times per step (the step
/// and its four stages), so 2000 steps stay at 10000 iterations, well inside lavapipe's limit.
pub const MAX_STEPS_PER_DISPATCH: u32 = 2000;

/// The kernel source: the generated prelude of shared constants, then the stages joined in
/// dependency order.
pub fn shader_source() -> String {
    [
        prelude::wgsl_prelude().as_str(),
        include_str!("../../shaders/common.wgsl"),
        include_str!("../../shaders/table.wgsl"),
        include_str!("../../shaders/blending.wgsl"),
        include_str!("../../shaders/aero.wgsl"),
        include_str!("../../shaders/dynamics.wgsl"),
        include_str!("../../shaders/spin.wgsl"),
        include_str!("../../shaders/settle.wgsl"),
        include_str!("../../shaders/kernels.wgsl"),
    ]
    .join("\n")
    .replace("WORKGROUP_SIZE", &workgroup_size().to_string())
}

pub use crate::error::GpuError;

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

/// A description of an adapter, for `spinx devices` and the backend line.
#[derive(Debug, Clone)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: wgpu::DeviceType,
    pub driver: String,
}

impl AdapterSummary {
    fn of(info: &wgpu::AdapterInfo) -> Self {
        AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: info.device_type,
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_owned(),
        }
    }

    /// A hardware GPU (not a software rasterizer).
    pub fn is_hardware(&self) -> bool {
        matches!(
            self.device_type,
            wgpu::DeviceType::DiscreteGpu
                | wgpu::DeviceType::IntegratedGpu
                | wgpu::DeviceType::VirtualGpu
        )
    }

    pub fn describe(&self) -> String {
        let kind = if self.is_hardware() {
            "hardware GPU"
        } else {
            "software adapter"
        };
        format!("{} ({kind}, {}, {})", self.name, self.backend, self.driver)
    }
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::VULKAN;
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu sees.
pub fn adapters() -> Vec<AdapterSummary> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(wgpu::Backends::VULKAN))
        .iter()
        .map(|a| AdapterSummary::of(&a.get_info()))
        .collect()
}

/// The shared device, queue and pipelines.
pub struct GpuContext {
    pub adapter: AdapterSummary,
    pub limits: wgpu::Limits,
    device: wgpu::Device,
    queue: wgpu::Queue,
    layout: wgpu::BindGroupLayout,
    integrate: wgpu::ComputePipeline,
    coefficients: wgpu::ComputePipeline,
    lost: Arc<AtomicBool>,
    errors: Arc<Mutex<Vec<String>>>,
}

/// The process's GPU context, created on first use: the best hardware adapter, else a
/// software one. `Err` says why there is none.
pub fn context() -> Result<&'static GpuContext, GpuError> {
    static CTX: OnceLock<Result<GpuContext, GpuError>> = OnceLock::new();
    CTX.get_or_init(|| pollster::block_on(create_context()))
        .as_ref()
        .map_err(Clone::clone)
}

async fn create_context() -> Result<GpuContext, GpuError> {
    let inst = instance();
    let mut all = inst.enumerate_adapters(wgpu::Backends::VULKAN).await;
    if all.is_empty() {
        return Err(GpuError(
            "no Vulkan adapter found (install a GPU driver, or Mesa's lavapipe: \
             apt-get install mesa-vulkan-drivers)"
                .into(),
        ));
    }
    // Hardware first (discrete, integrated, virtual), then software.
    let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    };
    all.sort_by_key(rank);
    let adapter = all.swap_remove(0);
    let summary = AdapterSummary::of(&adapter.get_info());
    // The defaults are the WebGPU minimums; ask for what the adapter has.
    let limits = adapter.limits();
    let (device, queue) = adapter
        .request_device(&wgpu::DeviceDescriptor {
            label: Some("spinx"),
            required_limits: limits.clone(),
            ..Default::default()
        })
        .await
        .map_err(|e| GpuError(format!("{}: cannot open the device: {e}", summary.name)))?;
    let lost = Arc::new(AtomicBool::new(false));
    let lost2 = lost.clone();
    device.set_device_lost_callback(move |_, _| lost2.store(true, Ordering::SeqCst));
    let errors = Arc::new(Mutex::new(Vec::new()));
    let errors2 = errors.clone();
    device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
        if let Ok(mut v) = errors2.lock() {
            v.push(e.to_string());
        }
    }));

    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("spinx kernels"),
        source: wgpu::ShaderSource::Wgsl(shader_source().into()),
    });
    let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("spinx bindings"),
        entries: &[
            storage(0, true),  // tables: breakpoints and values
            storage(1, true),  // guesses: cell-search guesses
            storage(2, true),  // descs: table descriptors
            storage(3, true),  // params: per-run parameters (SoA)
            storage(4, false), // state: per-lane state and statistics (SoA)
            wgpu::BindGroupLayoutEntry {
                binding: 5, // disp: this dispatch's lanes, runs and steps
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            storage(6, true),  // init: per-run initial states (SoA)
            storage(7, false), // results: per-run results (SoA), written as each run ends
            storage(8, false), // blocks: per-lane ring of finished settle blocks
            storage(9, false), // counters: the run queue, runs done, busy flags (atomic)
        ],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("spinx"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = |entry: &str| {
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
    };
    let integrate = pipeline("integrate");
    let coefficients = pipeline("coefficients");
    if let Some(e) = scope.pop().await {
        return Err(GpuError(format!(
            "{}: the kernels failed to compile: {e}",
            summary.name
        )));
    }
    Ok(GpuContext {
        adapter: summary,
        limits,
        device,
        queue,
        layout,
        integrate,
        coefficients,
        lost,
        errors,
    })
}

/// A database's tables on the device.
pub struct GpuTables {
    values: wgpu::Buffer,
    guesses: wgpu::Buffer,
    descs: wgpu::Buffer,
    moment_ref_pct: f64,
}

impl GpuContext {
    /// Uploads `db`'s tables (once per database).
    pub fn upload(&self, db: &Database) -> Result<GpuTables, GpuError> {
        let p = PackedTables::new(db).map_err(GpuError)?;
        let init = |label: &str, contents: &[u8]| {
            self.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents,
                    usage: wgpu::BufferUsages::STORAGE,
                })
        };
        Ok(GpuTables {
            values: init("tables", bytemuck::cast_slice(&p.values)),
            guesses: init("guesses", bytemuck::cast_slice(&p.guesses)),
            descs: init("descs", bytemuck::cast_slice(&p.descs)),
            moment_ref_pct: db.manifest.reference.moment_reference_pct_mac,
        })
    }

    fn check_health(&self) -> Result<(), GpuError> {
        if self.lost.load(Ordering::SeqCst) {
            return Err(GpuError(format!(
                "{}: the device was lost",
                self.adapter.name
            )));
        }
        let errs = self.errors.lock().map(|mut v| std::mem::take(&mut *v));
        match errs {
            Ok(v) if !v.is_empty() => Err(GpuError(format!(
                "{}: {}",
                self.adapter.name,
                v.join("; ").replace('\n', " ")
            ))),
            _ => Ok(()),
        }
    }

    /// The largest buffer one binding may hold.
    fn max_binding(&self) -> usize {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size) as usize
    }

    /// Most runs one call may hold (their parameters, initial states and results each within
    /// the binding limit).
    pub fn max_batch(&self) -> usize {
        let per = P_COUNT.max(R_COUNT).max(INIT_COUNT).max(XY_COUNT) * 4;
        // The coefficient kernel takes one invocation per point: within one dispatch's groups.
        (self.max_binding() / per)
            .min(self.max_groups_lanes())
            .clamp(1, MAX_GPU_STEPS - 1)
    }

    /// Invocations one dispatch can hold (its workgroups within one dimension).
    fn max_groups_lanes(&self) -> usize {
        self.limits.max_compute_workgroups_per_dimension as usize * workgroup_size() as usize
    }

    /// Most lanes in flight for runs keeping `block_cap` settle blocks each: the lanes' state
    /// and blocks within the binding limit, the workgroups within one dispatch dimension.
    pub fn max_lanes(&self, block_cap: u32) -> usize {
        let per = (S_COUNT * 4).max(block_cap as usize * B_COUNT * 4);
        (self.max_binding() / per)
            .min(self.max_groups_lanes())
            .max(1)
    }

    fn storage(&self, label: &str, contents: &[u8], extra: wgpu::BufferUsages) -> wgpu::Buffer {
        // A binding is never empty.
        let zero = [0u8; 16];
        let contents = if contents.is_empty() {
            &zero[..]
        } else {
            contents
        };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE | extra,
            })
    }

    /// A zeroed storage buffer of `bytes` (at least 16).
    fn zeroed(&self, label: &str, bytes: usize, extra: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(16) as u64,
            usage: wgpu::BufferUsages::STORAGE | extra,
            mapped_at_creation: false,
        })
    }

    fn bind_group(&self, tables: &GpuTables, b: &[&wgpu::Buffer; 7]) -> wgpu::BindGroup {
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("spinx"),
            layout: &self.layout,
            entries: &[
                entry(0, &tables.values),
                entry(1, &tables.guesses),
                entry(2, &tables.descs),
                entry(3, b[0]),
                entry(4, b[1]),
                entry(5, b[2]),
                entry(6, b[3]),
                entry(7, b[4]),
                entry(8, b[5]),
                entry(9, b[6]),
            ],
        })
    }

    /// One dispatch of `pipeline` over `invocations`, as its own submission (no single
    /// submission runs long).
    fn dispatch(
        &self,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        invocations: usize,
    ) {
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups((invocations as u32).div_ceil(workgroup_size()), 1, 1);
        }
        self.queue.submit([enc.finish()]);
    }

    /// Copies the first `bytes` of `buf` back to the host, once the work before it is done.
    fn read_back(&self, buf: &wgpu::Buffer, bytes: usize) -> Result<Vec<u8>, GpuError> {
        let dev = &self.device;
        let size = bytes as u64;
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buf, 0, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        dev.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError(format!("{}: {e}", self.adapter.name)))?;
        self.check_health()?;
        rx.recv()
            .map_err(|_| GpuError("readback never completed".into()))?
            .map_err(|e| GpuError(format!("readback failed: {e}")))?;
        let out = {
            let view = staging
                .get_mapped_range(..)
                .map_err(|e| GpuError(format!("readback failed: {e}")))?;
            view.to_vec()
        };
        staging.unmap();
        Ok(out)
    }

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
        let mut out = Vec::with_capacity(specs.len());
        let mut stats = StreamStats::default();
        let spd = steps_per_dispatch.clamp(1, MAX_STEPS_PER_DISPATCH);
        for call in specs.chunks(self.max_batch()) {
            let (r, s) = self.simulate_call(tables, call, spd, lanes, finished)?;
            out.extend(r);
            stats.add(&s);
        }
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
        if let Some(s) = specs.iter().find(|s| s.steps() >= MAX_GPU_STEPS) {
            return Err(GpuError(format!(
                "{}: {} steps, more than the GPU kernel counts ({MAX_GPU_STEPS}): use \
                 --backend cpu",
                s.name,
                s.steps()
            )));
        }
        let settled = specs.iter().any(|s| s.stop == Stop::Settled);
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
        let params = pack_params(specs, tables.moment_ref_pct);
        let init = pack_initial_states(specs);
        let usage = wgpu::BufferUsages::empty();
        let params_buf = self.storage("params", bytemuck::cast_slice(&params), usage);
        let init_buf = self.storage("init", bytemuck::cast_slice(&init), usage);
        let results_bytes = R_COUNT * n * 4;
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
        let longest = specs.iter().map(RunSpec::steps).max().unwrap_or(0);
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
                let uniform = self
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("dispatch"),
                        contents: bytemuck::bytes_of(&d),
                        usage: wgpu::BufferUsages::UNIFORM,
                    });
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
        let bound = specs.iter().map(|s| s.steps() + 1).sum::<usize>() / spd as usize + chunk + 1;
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
                if matches!(status, END_NON_FINITE | END_SPEED | END_RATE) {
                    let why = match status {
                        END_NON_FINITE => "a state became non-finite".to_owned(),
                        END_SPEED => {
                            format!("airspeed exceeds {} ft/s", spec.thresholds.max_speed_fps)
                        }
                        _ => format!(
                            "angular rate exceeds {} rad/s",
                            spec.thresholds.max_rate_rad_s
                        ),
                    };
                    return RunResult {
                        characteristics: SpinCharacteristics::divergent(),
                        final_state,
                        steps,
                        history: Vec::new(),
                        divergence: Some(format!("{why} at t = {:.2} s", steps as f64 * spec.dt_s)),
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

    /// The model at given states on the GPU: for each (run, alpha deg, beta deg, p, q, r rad/s,
    /// V ft/s), the six coefficients about the CG, Omega^ss, the three oscillatory rates
    /// (nondimensional) and the Kalviste case (0 for other methods).
    pub fn coefficients(
        &self,
        tables: &GpuTables,
        points: &[(RunSpec, [f64; 6])],
    ) -> Result<Vec<[f64; 11]>, GpuError> {
        let mut out = Vec::with_capacity(points.len());
        for batch in points.chunks(self.max_batch()) {
            let n = batch.len();
            let specs: Vec<RunSpec> = batch.iter().map(|(s, _)| s.clone()).collect();
            let params = pack_params(&specs, tables.moment_ref_pct);
            let mut xy = vec![0.0f32; XY_COUNT * n];
            // Each input and output by its own constant, so that moving one in the layout
            // moves it here too.
            const INPUTS: [usize; 6] = [X_ALPHA, X_BETA, X_P, X_Q, X_R, X_V];
            const OUTPUTS: [usize; 11] = [
                Y_COEFFS,
                Y_COEFFS + 1,
                Y_COEFFS + 2,
                Y_COEFFS + 3,
                Y_COEFFS + 4,
                Y_COEFFS + 5,
                Y_OMEGA_HAT,
                Y_OSC_HAT,
                Y_OSC_HAT + 1,
                Y_OSC_HAT + 2,
                Y_CASE,
            ];
            for (i, (_, x)) in batch.iter().enumerate() {
                for (k, v) in INPUTS.iter().zip(x) {
                    xy[k * n + i] = *v as f32;
                }
            }
            let d = DispatchDesc {
                lanes: n as u32,
                runs: n as u32,
                step_count: 0,
                slot: 0,
                block_cap: 1,
                busy_words: 0,
                pad: [0; 2],
            };
            let uniform = self
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("dispatch"),
                    contents: bytemuck::bytes_of(&d),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
            let none = wgpu::BufferUsages::empty();
            let params_buf = self.storage("params", bytemuck::cast_slice(&params), none);
            let xy_buf = self.storage(
                "points",
                bytemuck::cast_slice(&xy),
                wgpu::BufferUsages::COPY_SRC,
            );
            // The integration's buffers, unused here (one each: a buffer bound read-write
            // may not be bound twice in a dispatch).
            let unused: Vec<wgpu::Buffer> =
                (0..4).map(|_| self.zeroed("unused", 16, none)).collect();
            let bind = self.bind_group(
                tables,
                &[
                    &params_buf,
                    &xy_buf,
                    &uniform,
                    &unused[0],
                    &unused[1],
                    &unused[2],
                    &unused[3],
                ],
            );
            self.dispatch(&self.coefficients, &bind, n);
            let buf: Vec<f32> =
                bytemuck::pod_collect_to_vec(&self.read_back(&xy_buf, xy.len() * 4)?);
            for i in 0..n {
                out.push(OUTPUTS.map(|k| column(&buf, n, i, k)));
            }
        }
        Ok(out)
    }
}

fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buffer.as_entire_binding(),
    }
}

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
use crate::sim::spin::{RawAccumulator, SpinAccumulator, SpinCharacteristics};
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
        include_str!("../../shaders/kernels.wgsl"),
    ]
    .join("\n")
    .replace("WORKGROUP_SIZE", &workgroup_size().to_string())
}

pub use crate::error::GpuError;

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
            storage(3, true),  // params: per-trajectory parameters (SoA)
            storage(4, false), // state: per-trajectory state and statistics (SoA)
            wgpu::BindGroupLayoutEntry {
                binding: 5, // disp: this dispatch's range
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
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

    /// Most trajectories one batch may hold: every buffer within the binding limit, and the
    /// workgroups within one dispatch dimension.
    pub fn max_batch(&self) -> usize {
        let binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size) as usize;
        let per = S_COUNT.max(P_COUNT).max(XY_COUNT) * 4;
        let by_groups =
            self.limits.max_compute_workgroups_per_dimension as usize * workgroup_size() as usize;
        (binding / per).min(by_groups).max(1)
    }

    /// Runs `pipeline` over `n` items in dispatches of `step_count` steps up to `total` steps
    /// (one dispatch for the coefficient kernel), then reads `state` back.
    fn execute(
        &self,
        tables: &GpuTables,
        pipeline: &wgpu::ComputePipeline,
        n: usize,
        params: &[f32],
        state: &[f32],
        dispatches: &[(u32, u32)],
    ) -> Result<Vec<f32>, GpuError> {
        let dev = &self.device;
        let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(params),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let state_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("state"),
            contents: bytemuck::cast_slice(state),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        // One small uniform per dispatch, so a whole run is recorded without waiting.
        let uniforms: Vec<wgpu::Buffer> = dispatches
            .iter()
            .map(|&(begin, count)| {
                let d = DispatchDesc {
                    n: n as u32,
                    step_begin: begin,
                    step_count: count,
                    pad: 0,
                };
                dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("dispatch"),
                    contents: bytemuck::bytes_of(&d),
                    usage: wgpu::BufferUsages::UNIFORM,
                })
            })
            .collect();
        let groups = (n as u32).div_ceil(workgroup_size());
        for u in &uniforms {
            let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("spinx"),
                layout: &self.layout,
                entries: &[
                    entry(0, &tables.values),
                    entry(1, &tables.guesses),
                    entry(2, &tables.descs),
                    entry(3, &params_buf),
                    entry(4, &state_buf),
                    entry(5, u),
                ],
            });
            let mut enc = dev.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.dispatch_workgroups(groups, 1, 1);
            }
            // Each dispatch is its own submission: no single submission runs long.
            self.queue.submit([enc.finish()]);
        }
        let size = (state.len() * 4) as u64;
        let staging = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = dev.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&state_buf, 0, &staging, 0, size);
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
            bytemuck::cast_slice::<u8, f32>(&view).to_vec()
        };
        staging.unmap();
        Ok(out)
    }

    /// Simulates `specs` (all on the database of `tables`) and returns their results, in
    /// order. Large ensembles are split into batches within the buffer limits.
    pub fn simulate(
        &self,
        tables: &GpuTables,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
    ) -> Result<Vec<RunResult>, GpuError> {
        if let Some(s) = specs
            .iter()
            .find(|s| s.stop == crate::sim::settle::Stop::Settled)
        {
            return Err(GpuError(format!(
                "{}: [run] stop = \"settled\" runs on the CPU path only (the kernel integrates \
                 whole durations): use --backend cpu, or stop = \"duration\"",
                s.name
            )));
        }
        let mut out = Vec::with_capacity(specs.len());
        for batch in specs.chunks(self.max_batch()) {
            let spd = steps_per_dispatch.clamp(1, MAX_STEPS_PER_DISPATCH);
            out.extend(self.simulate_batch(tables, batch, spd)?);
        }
        Ok(out)
    }

    fn simulate_batch(
        &self,
        tables: &GpuTables,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
    ) -> Result<Vec<RunResult>, GpuError> {
        let n = specs.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let params = pack_params(specs, tables.moment_ref_pct);
        let state = pack_initial_state(specs);
        let total = specs.iter().map(RunSpec::steps).max().unwrap_or(0) as u32;
        let dispatches: Vec<(u32, u32)> = (0..total)
            .step_by(steps_per_dispatch as usize)
            .map(|b| (b, steps_per_dispatch.min(total - b)))
            .collect();
        let buf = self.execute(tables, &self.integrate, n, &params, &state, &dispatches)?;
        Ok((0..n)
            .map(|i| {
                let spec = &specs[i];
                let g = |k: usize| column(&buf, n, i, k);
                let status = g(S_STATUS) as u32;
                let final_state = state_of(&buf, n, i);
                if status != 0 {
                    let step = g(S_STOP_STEP) as usize;
                    let why = match status {
                        1 => "a state became non-finite".to_owned(),
                        2 => format!("airspeed exceeds {} ft/s", spec.thresholds.max_speed_fps),
                        _ => format!(
                            "angular rate exceeds {} rad/s",
                            spec.thresholds.max_rate_rad_s
                        ),
                    };
                    return RunResult {
                        characteristics: SpinCharacteristics::divergent(),
                        final_state,
                        steps: step,
                        history: Vec::new(),
                        divergence: Some(format!("{why} at t = {:.2} s", step as f64 * spec.dt_s)),
                        recovery: None,
                    };
                }
                let raw = RawAccumulator {
                    n: g(S_N),
                    alpha: (g(S_ALPHA), g(S_ALPHA + 1)),
                    beta: (g(S_BETA), g(S_BETA + 1)),
                    rate: (g(S_RATE), g(S_RATE + 1)),
                    speed: (g(S_SPEED), g(S_SPEED + 1)),
                    heading: g(S_HEADING),
                    first_t: g(S_FIRST_T),
                    last_t: g(S_LAST_T),
                    last_vertical_rate: g(S_LAST_VRATE),
                    n_pos: g(S_N_POS),
                    n_neg: g(S_N_NEG),
                    last_crossing: g(S_LAST_CROSSING),
                    next_turn: g(S_NEXT_TURN),
                    turns: (g(S_TURNS), g(S_TURNS + 1), g(S_TURNS + 2)),
                };
                RunResult {
                    characteristics: SpinAccumulator::from_raw(&raw).finish(&spec.thresholds),
                    final_state,
                    steps: spec.steps(),
                    history: Vec::new(),
                    divergence: None,
                    recovery: None,
                }
            })
            .collect())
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
            let buf = self.execute(tables, &self.coefficients, n, &params, &xy, &[(0, 0)])?;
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

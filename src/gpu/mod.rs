//! The GPU path: thousands of trajectories at once, one invocation each, in WGSL compute
//! shaders (`shaders/*.wgsl`) through wgpu. The CPU path (`sim`) is the f64 reference it is
//! verified against (`spinx verify`, `tests/gpu.rs`).
//!
//! One device and pipeline per process ([`context`]); tables cross to the device once per
//! database ([`GpuTables`]); the integration runs in dispatches of a bounded number of steps
//! with the state kept on the device, and only the statistics come back.

pub mod pack;
pub mod pack_runs;
pub mod prelude;
pub mod queue;
pub mod verify;

pub use queue::{CHUNK, DEFAULT_LANES, MAX_GPU_STEPS, StreamStats};

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use wgpu::util::DeviceExt;

use crate::model::database::Database;
use crate::sim::run::RunSpec;
use pack::*;
use pack_runs::*;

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
        include_str!("../../shaders/recovery.wgsl"),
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
    /// What "full" is in a named recovery input: the control tables' ends.
    full: crate::sim::schedule::FullDeflections,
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
            full: crate::sim::schedule::FullDeflections::of(db),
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

    /// One dispatch's uniform (`disp` of common.wgsl).
    fn dispatch_uniform(&self, d: &DispatchDesc) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("dispatch"),
                contents: bytemuck::bytes_of(d),
                usage: wgpu::BufferUsages::UNIFORM,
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
            let params = pack_params(&specs, tables.moment_ref_pct, &tables.full);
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
            let uniform = self.dispatch_uniform(&d);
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

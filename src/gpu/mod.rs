//! The GPU path: a headless wgpu context (created once, shared by every kernel) and the compute kernels, one
//! file stem per kernel on both sides (`shaders/sweep.wgsl` ↔ `src/gpu/sweep.rs`). The kernels compute in f32
//! and are ports of [`crate::cpu`]; the mathematics is documented there, and `forcesweep validate` and the tests
//! hold every kernel against it.
//!
//! pollster is used only here, at the outer edge: everything above this module is synchronous.

/// Arm mathematics shared by the compute kernels (H, its Cholesky factor, solves, σ_max, atan2).
pub const ARM_PRELUDE: &str = include_str!("../../shaders/arm.wgsl");

/// A compute kernel's WGSL for an n-link arm: the shared prelude, then the kernel with its `const N` line set.
pub fn kernel_source(kernel: &str, n: usize) -> String {
    const N_LINE: &str = "const N: u32 = 4u;";
    assert!(kernel.contains(N_LINE), "a kernel must declare `{N_LINE}`");
    format!(
        "{ARM_PRELUDE}\n{}",
        kernel.replacen(N_LINE, &format!("const N: u32 = {n}u;"), 1)
    )
}

pub mod heatmap;
pub mod rollout;
pub mod sweep;

use anyhow::{bail, Context};
use serde::Serialize;

/// How to pick an adapter (`--backend`, `--adapter`).
#[derive(Debug, Clone, Default, clap::Args, serde::Deserialize)]
pub struct GpuOptions {
    /// GPU backend: vulkan, gl, metal, dx12, or all (default: the platform's primary backends, then GL).
    #[arg(long)]
    pub backend: Option<String>,
    /// Pick the first adapter whose name contains this text (case-insensitive), e.g. llvmpipe.
    #[arg(long)]
    pub adapter: Option<String>,
}

/// What to install when no adapter is found.
pub const NO_ADAPTER_HINT: &str =
    "no GPU adapter found: install a GPU driver, or Mesa's software Vulkan \
     (Debian/Ubuntu: apt-get install mesa-vulkan-drivers)";

/// Parses `--backend`.
pub fn backends(opt: Option<&str>) -> anyhow::Result<wgpu::Backends> {
    Ok(match opt.map(|s| s.to_ascii_lowercase()).as_deref() {
        None => wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY | wgpu::Backends::GL),
        Some("all") => wgpu::Backends::all(),
        Some("vulkan") => wgpu::Backends::VULKAN,
        Some("gl") => wgpu::Backends::GL,
        Some("metal") => wgpu::Backends::METAL,
        Some("dx12") => wgpu::Backends::DX12,
        Some(other) => bail!("--backend {other}: expected vulkan, gl, metal, dx12 or all"),
    })
}

fn instance(b: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = b;
    wgpu::Instance::new(desc)
}

/// A description of one adapter, as `forcesweep info` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
    pub max_compute_invocations_per_workgroup: u32,
    pub shader_f64: bool,
}

fn summarize(a: &wgpu::Adapter) -> AdapterSummary {
    let info = a.get_info();
    let l = a.limits();
    AdapterSummary {
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: info.driver,
        driver_info: info.driver_info,
        max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
        max_buffer_size: l.max_buffer_size,
        max_compute_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
        max_compute_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
        shader_f64: a.features().contains(wgpu::Features::SHADER_F64),
    }
}

/// Every adapter visible through the chosen backends.
pub fn list_adapters(opts: &GpuOptions) -> anyhow::Result<Vec<AdapterSummary>> {
    let inst = instance(backends(opts.backend.as_deref())?);
    let adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
    Ok(adapters.iter().map(summarize).collect())
}

/// The device and queue, created once per process and shared by every kernel.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    /// CPU or integrated adapter with mappable storage buffers: results are read in place, without a copy.
    pub unified_memory: bool,
}

impl Gpu {
    /// Opens the best adapter that matches `opts` (discrete, then integrated, virtual, CPU); `Ok(None)` when
    /// there is none at all.
    pub fn new(opts: &GpuOptions) -> anyhow::Result<Option<Gpu>> {
        let inst = instance(backends(opts.backend.as_deref())?);
        let mut adapters = pollster::block_on(inst.enumerate_adapters(wgpu::Backends::all()));
        if let Some(want) = &opts.adapter {
            let want = want.to_lowercase();
            let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
            adapters.retain(|a| a.get_info().name.to_lowercase().contains(&want));
            if adapters.is_empty() {
                bail!(
                    "--adapter {want}: no adapter matches (found: {})",
                    names.join(", ")
                );
            }
        }
        let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        adapters.sort_by_key(|a| (rank(a), a.get_info().backend != wgpu::Backend::Vulkan));
        let Some(adapter) = adapters.into_iter().next() else {
            return Ok(None);
        };
        let summary = summarize(&adapter);
        let unified_memory = matches!(
            adapter.get_info().device_type,
            wgpu::DeviceType::Cpu | wgpu::DeviceType::IntegratedGpu
        ) && adapter
            .features()
            .contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS);
        let features = if unified_memory {
            wgpu::Features::MAPPABLE_PRIMARY_BUFFERS
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("forcesweep"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .with_context(|| format!("cannot open a device on {}", summary.name))?;
        Ok(Some(Gpu {
            device,
            queue,
            adapter: summary,
            unified_memory,
        }))
    }

    /// Like [`Gpu::new`], but a missing adapter is an error naming what to install.
    pub fn require(opts: &GpuOptions) -> anyhow::Result<Gpu> {
        Gpu::new(opts)?.ok_or_else(|| anyhow::anyhow!("{NO_ADAPTER_HINT}"))
    }

    /// `name (backend, type)` for summaries and logs.
    pub fn describe(&self) -> String {
        format!(
            "{} ({}, {})",
            self.adapter.name, self.adapter.backend, self.adapter.device_type
        )
    }

    /// Compiles a compute kernel without the runtime bounds checks and loop guards, so that the driver can
    /// unroll its fixed-size loops and keep per-invocation arrays in registers (about 2× on lavapipe).
    ///
    /// # Safety
    /// Every index the kernel computes must be in bounds for the buffers it will be given; each caller states
    /// why that holds for its kernel.
    pub unsafe fn trusted_compute_pipeline(
        &self,
        label: &str,
        source: String,
    ) -> anyhow::Result<wgpu::ComputePipeline> {
        let module = self.checked(&format!("compiling shaders/{label}.wgsl"), || {
            // SAFETY: the caller guarantees in-bounds indexing (see the function's contract)
            unsafe {
                self.device.create_shader_module_trusted(
                    wgpu::ShaderModuleDescriptor {
                        label: Some(label),
                        source: wgpu::ShaderSource::Wgsl(source.into()),
                    },
                    wgpu::ShaderRuntimeChecks::unchecked(),
                )
            }
        })?;
        self.checked(&format!("creating the {label} pipeline"), || {
            self.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(label),
                    layout: None,
                    module: &module,
                    entry_point: Some("main"),
                    compilation_options: Default::default(),
                    cache: None,
                })
        })
    }

    /// Maps `slice` for reading once the submission `index` has finished; `what` names it in errors.
    pub fn map_read(
        &self,
        slice: &wgpu::BufferSlice,
        index: wgpu::SubmissionIndex,
        what: &str,
    ) -> anyhow::Result<()> {
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .with_context(|| format!("waiting for the {what}"))?;
        rx.recv()
            .context("the GPU dropped the readback")?
            .with_context(|| format!("mapping the {what}"))
    }

    /// Runs `f` inside a validation error scope and turns a captured error into an `anyhow` error.
    pub fn checked<T>(&self, what: &str, f: impl FnOnce() -> T) -> anyhow::Result<T> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        if let Some(err) = pollster::block_on(scope.pop()) {
            bail!("{what}: {err}");
        }
        Ok(out)
    }
}

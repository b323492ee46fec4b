//! Host side of `shaders/heatmap.wgsl`: renders a field through a colormap into an off-screen RGBA8 texture and
//! reads it back. The colour rule and its CPU twin live in [`crate::colour::heat`].
//!
//! Keep [`GpuHeatParams`] in sync with `struct HeatParams` in shaders/heatmap.wgsl (tests/structure/gpu_layout.rs).

use anyhow::{bail, Context};
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::Gpu;
use crate::colour::heat::{Field, HeatStyle, Scale, CONTOUR, MASK_DARK, MASK_LIGHT, MAX_LEVELS};

pub const SHADER: &str = include_str!("../../shaders/heatmap.wgsl");
const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Keep in sync with `struct HeatParams` in shaders/heatmap.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuHeatParams {
    pub ni: u32,
    pub nj: u32,
    pub width: u32,
    pub height: u32,
    pub vmin: f32,
    pub vmax: f32,
    pub log_scale: u32,
    pub n_levels: u32,
    pub levels: [[f32; 4]; 2],
    pub mask_light: u32,
    pub mask_dark: u32,
    pub contour: u32,
    pub top: u32,
}

fn pack(c: [u8; 3]) -> u32 {
    c[0] as u32 | (c[1] as u32) << 8 | (c[2] as u32) << 16 | 0xff00_0000
}

/// The render pipeline, created once and reused for every figure.
pub struct HeatmapKernel<'g> {
    gpu: &'g Gpu,
    pipeline: wgpu::RenderPipeline,
}

impl<'g> HeatmapKernel<'g> {
    pub fn new(gpu: &'g Gpu) -> anyhow::Result<Self> {
        let module = gpu.checked("compiling shaders/heatmap.wgsl", || {
            gpu.device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("heatmap.wgsl"),
                    source: wgpu::ShaderSource::Wgsl(SHADER.into()),
                })
        })?;
        let pipeline = gpu.checked("creating the heatmap pipeline", || {
            gpu.device
                .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some("heatmap"),
                    layout: None,
                    vertex: wgpu::VertexState {
                        module: &module,
                        entry_point: Some("vs"),
                        compilation_options: Default::default(),
                        buffers: &[],
                    },
                    primitive: wgpu::PrimitiveState::default(),
                    depth_stencil: None,
                    multisample: wgpu::MultisampleState::default(),
                    fragment: Some(wgpu::FragmentState {
                        module: &module,
                        entry_point: Some("fs"),
                        compilation_options: Default::default(),
                        targets: &[Some(wgpu::ColorTargetState {
                            format: FORMAT,
                            blend: None,
                            write_mask: wgpu::ColorWrites::ALL,
                        })],
                    }),
                    multiview_mask: None,
                    cache: None,
                })
        })?;
        Ok(HeatmapKernel { gpu, pipeline })
    }

    /// Renders `f` into a W×H RGBA8 image (rows from the top, no padding).
    pub fn render(&self, f: &Field, st: &HeatStyle, w: u32, h: u32) -> anyhow::Result<Vec<u8>> {
        let dev = &self.gpu.device;
        let max_dim = dev.limits().max_texture_dimension_2d;
        if w == 0 || h == 0 || w > max_dim || h > max_dim {
            bail!("a {w}×{h} plot does not fit the device's textures (at most {max_dim} pixels a side)");
        }
        let bytes = (f.values.len() * 4) as u64;
        if bytes > dev.limits().max_storage_buffer_binding_size {
            bail!(
                "a field of {}×{} cells is too large to upload; thin it first",
                f.ni,
                f.nj
            );
        }
        let bind = self.bind(f, st, w, h)?;
        let tex = dev.create_texture(&wgpu::TextureDescriptor {
            label: Some("heatmap target"),
            size: extent(w, h),
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("heatmap readback"),
            size: (row * h) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let index = self.draw(&bind, &tex, &readback, row, w, h);
        let slice = readback.slice(..);
        self.gpu.map_read(&slice, index, "heatmap")?;
        let mut out = Vec::with_capacity((w * h * 4) as usize);
        {
            let data = slice.get_mapped_range().context("reading the heatmap")?;
            for y in 0..h as usize {
                let start = y * row as usize;
                out.extend_from_slice(&data[start..start + (w * 4) as usize]);
            }
        }
        readback.unmap();
        Ok(out)
    }

    /// The parameters, field and colormap of one plot, uploaded and bound.
    fn bind(&self, f: &Field, st: &HeatStyle, w: u32, h: u32) -> anyhow::Result<wgpu::BindGroup> {
        let dev = &self.gpu.device;
        let p = params(f, st, w, h);
        let lut: Vec<u32> = st.cmap.table().iter().map(|c| pack(*c)).collect();
        let buffers = [
            (
                "heatmap params",
                bytemuck::bytes_of(&p),
                wgpu::BufferUsages::UNIFORM,
            ),
            (
                "heatmap field",
                bytemuck::cast_slice(&f.values),
                wgpu::BufferUsages::STORAGE,
            ),
            (
                "heatmap colormap",
                bytemuck::cast_slice(&lut),
                wgpu::BufferUsages::STORAGE,
            ),
        ]
        .map(|(label, contents, usage)| {
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        });
        let layout = self.pipeline.get_bind_group_layout(0);
        let [p, f, l] = &buffers;
        self.gpu.bind_buffers("heatmap", &layout, &[p, f, l])
    }

    /// Draws the plot into `tex` and copies it to `readback` (rows of `row` bytes); returns the submission.
    fn draw(
        &self,
        bind: &wgpu::BindGroup,
        tex: &wgpu::Texture,
        readback: &wgpu::Buffer,
        row: u32,
        w: u32,
        h: u32,
    ) -> wgpu::SubmissionIndex {
        let view = tex.create_view(&Default::default());
        let mut enc = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("heatmap"),
            });
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("heatmap"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::WHITE),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.draw(0..3, 0..1);
        }
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: tex,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            extent(w, h),
        );
        self.gpu.queue.submit([enc.finish()])
    }
}

fn extent(w: u32, h: u32) -> wgpu::Extent3d {
    wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    }
}

/// The parameter block of one plot (keep in sync with `struct HeatParams`).
fn params(f: &Field, st: &HeatStyle, w: u32, h: u32) -> GpuHeatParams {
    let mut p = GpuHeatParams::zeroed();
    p.ni = f.ni as u32;
    p.nj = f.nj as u32;
    p.width = w;
    p.height = h;
    p.vmin = st.vmin;
    p.vmax = st.vmax;
    p.log_scale = (st.scale == Scale::Log) as u32;
    p.n_levels = st.levels.len().min(MAX_LEVELS) as u32;
    for (k, l) in st.levels.iter().take(MAX_LEVELS).enumerate() {
        p.levels[k / 4][k % 4] = *l;
    }
    p.mask_light = pack(MASK_LIGHT);
    p.mask_dark = pack(MASK_DARK);
    p.contour = pack(CONTOUR);
    p.top = pack(st.cmap.table()[255]);
    p
}

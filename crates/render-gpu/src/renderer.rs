//! [`GpuRenderer`]: the region's densities in a 3D texture, and the two
//! passes as one command buffer of per-slice dispatches of
//! `slicing.wgsl`.

use crate::AdapterSummary;
use bytemuck::{Pod, Zeroable};
use tvr_composite::{Framelet, Rgba};
use tvr_error::{FileError, Result};
use tvr_frame::screen::{bounds_of, project, screen_rect, Bounds};
use tvr_frame::{Held, Job, PassStats, RegionRenderer, EYE_EPSILON, LIGHT_EPSILON};
use tvr_slicing::box_slice_polygon;
use tvr_volume::Quantised;

/// How the densities are stored on the GPU: the narrowest format that
/// holds every density exactly (the shader interpolates from eight loads
/// in f32, so no format costs precision).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VolumeFormat {
    /// `R8Uint` numerators `q` of `d = q/levels`, `levels ≤ 255` (8-bit data).
    R8Uint,
    /// `R16Uint` numerators, `levels ≤ 65535` (16-bit and 12-bit data).
    R16Uint,
    /// `R32Float`: any densities.
    R32Float,
}

impl VolumeFormat {
    /// The shader's declaration of the volume and its read of one voxel.
    fn wgsl(self) -> (&'static str, &'static str) {
        match self {
            VolumeFormat::R32Float => (
                "@group(0) @binding(1) var volume: texture_3d<f32>;",
                "textureLoad(volume, i, 0).r",
            ),
            _ => (
                "@group(0) @binding(1) var volume: texture_3d<u32>;",
                "f32(textureLoad(volume, i, 0).r) * fr.levels.x",
            ),
        }
    }

    fn texture(self) -> wgpu::TextureFormat {
        match self {
            VolumeFormat::R8Uint => wgpu::TextureFormat::R8Uint,
            VolumeFormat::R16Uint => wgpu::TextureFormat::R16Uint,
            VolumeFormat::R32Float => wgpu::TextureFormat::R32Float,
        }
    }

    fn sample_type(self) -> wgpu::TextureSampleType {
        match self {
            VolumeFormat::R32Float => wgpu::TextureSampleType::Float { filterable: false },
            _ => wgpu::TextureSampleType::Uint,
        }
    }

    /// The texture's bytes for `data`: numerators of `levels` or floats.
    fn bytes(self, data: &[f32], levels: f64) -> Vec<u8> {
        let q = |d: f32| (d as f64 * levels).round();
        match self {
            VolumeFormat::R8Uint => data.iter().map(|&d| q(d) as u8).collect(),
            VolumeFormat::R16Uint => data
                .iter()
                .flat_map(|&d| (q(d) as u16).to_le_bytes())
                .collect(),
            VolumeFormat::R32Float => bytemuck::cast_slice(data).to_vec(),
        }
    }

    /// The narrowest format holding every density of `data` exactly, with
    /// the numerator scale: integer data over an integer range have
    /// densities `q/levels` with `levels = hi − lo`.
    fn of(data: &[f32], range: (f64, f64)) -> (VolumeFormat, f64) {
        let levels = range.1 - range.0;
        let exact = |max: f64| {
            levels >= 1.0
                && levels <= max
                && levels.fract() == 0.0
                && data.iter().all(|&d| {
                    let q = (d as f64 * levels).round();
                    ((q * (1.0 / levels)) as f32) == d
                })
        };
        if exact(255.0) {
            (VolumeFormat::R8Uint, levels)
        } else if exact(65535.0) {
            (VolumeFormat::R16Uint, levels)
        } else {
            (VolumeFormat::R32Float, 1.0)
        }
    }
}

/// The per-frame constants of `slicing.wgsl`'s `Frame` (same layout).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct FrameUniform {
    eye: [f32; 4],
    f: [f32; 4],
    r: [f32; 4],
    u: [f32; 4],
    ray_ab: [f32; 4],
    h: [f32; 4],
    l: [f32; 4],
    e_x: [f32; 4],
    e_y: [f32; 4],
    scale: [f32; 4],
    offset: [f32; 4],
    vlo: [f32; 4],
    vhi: [f32; 4],
    closed: [u32; 4],
    global: [i32; 4],
    origin: [i32; 4],
    rect: [u32; 4],
    shade: [f32; 4],
    misc: [f32; 4],
    curve_start: [u32; 4],
    curve_count: [u32; 4],
    bricks: [u32; 4],
    levels: [f32; 4],
}

/// `slicing.wgsl`'s `Block`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct BlockUniform {
    c0: f32,
    spacing: f32,
    k0: u32,
    count: u32,
    updates: u32,
    light_i0: u32,
    light_j0: u32,
    eye_x0: u32,
    eye_y0: u32,
    pad: [u32; 3],
}

/// One block of slices as the dispatches cover it: the uniform, and the
/// texel and pixel counts of its bounds (`None`: nothing to draw).
struct BlockPlan {
    uniform: BlockUniform,
    light: Option<(u32, u32)>,
    eye: Option<(u32, u32)>,
}

/// Bytes of light-buffer ring a frame may hold: this many texels' worth
/// decides the block length (at most [`MAX_BLOCK`] slices).
const RING_BYTES: usize = 64 << 20;
/// The longest block of slices one pair of dispatches draws.
const MAX_BLOCK: usize = 32;
/// Blocks recorded between two looks at the frame-cancel switch.
const CANCEL_CHECK_BLOCKS: usize = 8;

/// The passes' pipelines for one volume format.
#[derive(Debug)]
struct Pipelines {
    layout0: wgpu::BindGroupLayout,
    eye: wgpu::ComputePipeline,
    light: wgpu::ComputePipeline,
    blur_x: wgpu::ComputePipeline,
    blur_y: wgpu::ComputePipeline,
    ceiling: wgpu::ComputePipeline,
}

/// The region's densities as the shaders read them, and the density
/// range of each brick of 8³ voxels (with the next voxel up on each axis,
/// which a sample in the brick also reads), for empty-space skipping.
#[derive(Debug)]
struct Volume {
    view: wgpu::TextureView,
    format: VolumeFormat,
    levels: f64,
    pipelines: std::sync::Arc<Pipelines>,
    bricks: [usize; 3],
    ranges: Vec<(f32, f32)>,
}

/// Voxels a side of a skipping brick.
const BRICK: usize = 8;

/// Each brick's density range, `x` fastest, of a grid of `n` voxels of
/// density `at(i)`.
fn brick_ranges(n: [usize; 3], at: impl Fn(usize) -> f32) -> ([usize; 3], Vec<(f32, f32)>) {
    let nb = n.map(|v| v.div_ceil(BRICK));
    let mut out = vec![(f32::INFINITY, f32::NEG_INFINITY); nb[0] * nb[1] * nb[2]];
    for bz in 0..nb[2] {
        for by in 0..nb[1] {
            for bx in 0..nb[0] {
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                let span = |b: usize, a: usize| b * BRICK..(b * BRICK + BRICK + 1).min(n[a]);
                for k in span(bz, 2) {
                    for j in span(by, 1) {
                        let row = n[0] * (j + n[1] * k);
                        for i in row + bx * BRICK..row + (bx * BRICK + BRICK + 1).min(n[0]) {
                            let v = at(i);
                            lo = lo.min(v);
                            hi = hi.max(v);
                        }
                    }
                }
                out[bx + nb[0] * (by + nb[1] * bz)] = (lo, hi);
            }
        }
    }
    (nb, out)
}

/// The GPU half-angle renderer of one region.
#[derive(Debug)]
pub struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    summary: AdapterSummary,
    /// The largest 3D texture side the adapter takes (lowered by tests).
    max_3d: u32,
    layout1: wgpu::BindGroupLayout,
    /// The passes' pipelines for each volume format, made when a volume
    /// first needs them.
    pipelines: std::sync::Mutex<Vec<(VolumeFormat, std::sync::Arc<Pipelines>)>>,
    /// Whether the device writes timestamps.
    timestamps: bool,
    /// GPU milliseconds of the last pass 1 and pass 2 (with timestamps).
    gpu_ms: std::sync::Mutex<[Option<f64>; 2]>,
    /// Bytes between two blocks' uniforms (the adapter's offset alignment).
    slice_stride: u64,
    volume: Option<Volume>,
}

fn storage(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// The smallest bounds holding both.
fn hull(a: Option<Bounds>, b: Option<Bounds>) -> Option<Bounds> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Bounds {
            x0: a.x0.min(b.x0),
            x1: a.x1.max(b.x1),
            y0: a.y0.min(b.y0),
            y1: a.y1.max(b.y1),
        }),
        (a, b) => a.or(b),
    }
}

fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: b.as_entire_binding(),
    }
}

fn v4(v: tvr_scene::DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

impl GpuRenderer {
    /// The renderer on `adapter`: a device with the adapter's own limits
    /// and the passes' pipelines.
    pub(crate) fn on(adapter: wgpu::Adapter, summary: AdapterSummary) -> Result<GpuRenderer> {
        let limits = adapter.limits();
        // Timestamps where the adapter has them, for the passes' GPU times.
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("tvr"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| FileError::usage(format!("{}: could not open the GPU: {e}", summary.name)))?;
        let layout1 = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("block"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(
                        std::mem::size_of::<BlockUniform>() as u64
                    ),
                },
                count: None,
            }],
        });
        Ok(GpuRenderer {
            slice_stride: {
                let align = u64::from(limits.min_uniform_buffer_offset_alignment).max(16);
                (std::mem::size_of::<BlockUniform>() as u64).div_ceil(align) * align
            },
            max_3d: limits.max_texture_dimension_3d,
            device,
            queue,
            summary,
            layout1,
            pipelines: std::sync::Mutex::new(Vec::new()),
            timestamps: features.contains(wgpu::Features::TIMESTAMP_QUERY),
            gpu_ms: std::sync::Mutex::new([None; 2]),
            volume: None,
        })
    }

    /// The passes' pipelines for volumes of `format`, made once.
    fn pipelines(&self, format: VolumeFormat) -> std::sync::Arc<Pipelines> {
        let mut made = self.pipelines.lock().expect("the pipelines' lock");
        if let Some((_, p)) = made.iter().find(|(f, _)| *f == format) {
            return p.clone();
        }
        let (decl, load) = format.wgsl();
        let source = include_str!("slicing.wgsl")
            .replace("VOLUME_DECL", decl)
            .replace("VOLUME_LOAD", load);
        let device = &self.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("slicing.wgsl"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout0 = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Texture {
                        sample_type: format.sample_type(),
                        view_dimension: wgpu::TextureViewDimension::D3,
                        multisampled: false,
                    },
                    count: None,
                },
                storage(2, true),
                storage(3, false),
                storage(4, false),
                storage(5, false),
                storage(6, false),
                storage(7, true),
                storage(8, false),
                storage(9, true),
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("slicing"),
            bind_group_layouts: &[Some(&layout0), Some(&self.layout1)],
            immediate_size: 0,
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let p = std::sync::Arc::new(Pipelines {
            eye: pipeline("eye_block"),
            light: pipeline("light_block"),
            blur_x: pipeline("blur_x"),
            blur_y: pipeline("blur_y"),
            ceiling: pipeline("ceiling"),
            layout0,
        });
        made.push((format, p.clone()));
        p
    }

    /// The adapter this renderer runs on.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.summary
    }

    /// The GPU time of the last pass 1 and pass 2 in milliseconds (from
    /// timestamp queries, where the adapter has them), and forgets them.
    pub fn take_gpu_ms(&self) -> [Option<f64>; 2] {
        std::mem::take(&mut *self.gpu_ms.lock().expect("the timings' lock"))
    }

    /// The format the prepared densities are stored in.
    pub fn volume_format(&self) -> Option<VolumeFormat> {
        self.volume.as_ref().map(|v| v.format)
    }

    /// Lowers the largest 3D texture side this renderer takes, so a test
    /// can show the too-big error without allocating gigabytes.
    pub fn limit_texture_3d(&mut self, side: u32) {
        self.max_3d = self.max_3d.min(side);
    }

    fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(16),
            usage,
            mapped_at_creation: false,
        })
    }

    fn init(&self, label: &str, bytes: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        let b = self.buffer(
            label,
            bytes.len() as u64,
            usage | wgpu::BufferUsages::COPY_DST,
        );
        self.queue.write_buffer(&b, 0, bytes);
        b
    }

    /// Reads `len` bytes of `buf` (a MAP_READ buffer) back.
    fn read(&self, buf: &wgpu::Buffer, len: u64) -> Vec<u8> {
        if len == 0 {
            return Vec::new();
        }
        let slice = buf.slice(0..len);
        slice.map_async(wgpu::MapMode::Read, |r| {
            r.expect("a GPU read-back buffer maps");
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .expect("the GPU finishes the frame");
        let bytes = slice
            .get_mapped_range()
            .expect("the mapped range is readable")
            .to_vec();
        buf.unmap();
        bytes
    }

    /// Runs the passes of `job` over its slices: with `eye`, pass 2 from
    /// the light buffer `initial` (framelet pixels and the samples); else
    /// pass 1 from full light (the final light buffer and the samples).
    fn run(&self, job: &Job<'_>, initial: &[f32], eye: bool) -> (Framelet, Vec<f32>, u64) {
        let plan = job.plan;
        let res = plan.light.res;
        let slices = job.region.slice_range(plan.slices);
        let rect = if eye {
            screen_rect(plan, &job.region)
        } else {
            tvr_composite::Rect {
                x: 0,
                y: 0,
                w: 0,
                h: 0,
            }
        };
        let empty = Framelet {
            rect,
            pixels: Vec::new(),
        };
        if slices.is_empty() || (eye && rect.w * rect.h == 0) {
            return (empty, initial.to_vec(), 0);
        }
        let volume = self
            .volume
            .as_ref()
            .expect("GpuRenderer::prepare runs before any pass");
        let shading = job.shading;
        let n = job.held.global.map(|v| v as f64);
        let size = plan.size;
        let scale = tvr_scene::DVec3::new(n[0] / size.x, n[1] / size.y, n[2] / size.z);
        let offset = tvr_scene::DVec3::new(0.5 * n[0] - 0.5, 0.5 * n[1] - 0.5, 0.5 * n[2] - 0.5);
        let cam = &plan.camera;
        let t = cam.tan_half_fov();
        let (w, h) = (cam.width as f64, cam.height as f64);
        let tw = t * w / h;
        let l_dot_h = plan.l.dot(plan.h);
        let eye_h = plan.eye.dot(plan.h);
        let sigma = shading.scattering * (plan.spacing / l_dot_h).sqrt() / plan.light.texel_size();
        let rad = if shading.scattering > 0.0 {
            (3.0 * sigma).ceil().max(0.0) as usize
        } else {
            0
        };
        let weights: Vec<f32> = if rad > 0 {
            let g = |i: f64| (-(i * i) / (2.0 * sigma * sigma)).exp();
            let norm: f64 = (-(rad as isize)..=rad as isize).map(|i| g(i as f64)).sum();
            (-(rad as isize)..=rad as isize)
                .map(|i| (g(i as f64) / norm) as f32)
                .collect()
        } else {
            vec![0.0]
        };
        // Curves: every point with the slope to the next.
        let mut points: Vec<[f32; 4]> = Vec::new();
        let (mut start, mut count) = ([0u32; 4], [0u32; 4]);
        for (c, curve) in job.transfer.curves.iter().enumerate() {
            let p = curve.points();
            start[c] = points.len() as u32;
            count[c] = p.len() as u32;
            for (i, &(x, y)) in p.iter().enumerate() {
                let slope = match p.get(i + 1) {
                    Some(&(x1, y1)) => (y1 - y) / (x1 - x),
                    None => 0.0,
                };
                points.push([x as f32, y as f32, slope as f32, 0.0]);
            }
        }
        let region = &job.region;
        let frame = FrameUniform {
            eye: v4(plan.eye, eye_h),
            f: v4(plan.basis.f, 0.0),
            r: v4(plan.basis.r, 0.0),
            u: v4(plan.basis.u, 0.0),
            // a = x·2tw/W + tw/W − tw, b = y·(−2t/H) + t − t/H.
            ray_ab: [
                (2.0 * tw / w) as f32,
                (tw / w - tw) as f32,
                (-2.0 * t / h) as f32,
                (t - t / h) as f32,
            ],
            h: v4(plan.h, 0.0),
            l: v4(plan.l, l_dot_h),
            e_x: v4(plan.light.e_x, plan.light.a),
            e_y: v4(plan.light.e_y, res as f64),
            scale: v4(scale, 0.0),
            offset: v4(offset, 0.0),
            vlo: std::array::from_fn(|a| {
                if a < 3 {
                    (region.lo[a] * n[a] - 0.5) as f32
                } else {
                    0.0
                }
            }),
            vhi: std::array::from_fn(|a| {
                if a < 3 {
                    (region.hi[a] * n[a] - 0.5) as f32
                } else {
                    0.0
                }
            }),
            closed: std::array::from_fn(|a| (a < 3 && region.hi_closed[a]) as u32),
            global: std::array::from_fn(|a| if a < 3 { job.held.global[a] as i32 } else { 0 }),
            origin: std::array::from_fn(|a| if a < 3 { job.held.origin[a] as i32 } else { 0 }),
            rect: [rect.x as u32, rect.y as u32, rect.w as u32, rect.h as u32],
            shade: [
                (plan.spacing / plan.voxel_spacing) as f32,
                shading.ambient as f32,
                shading.diffuse as f32,
                if plan.front_to_back { 1.0 } else { 0.0 },
            ],
            // Early termination as the CPU's: light texels without
            // scattering, pixels front to back.
            misc: [
                (plan.spacing / l_dot_h / plan.voxel_spacing) as f32,
                rad as f32,
                if rad == 0 && shading.diffuse > 0.0 {
                    (LIGHT_EPSILON / shading.diffuse.max(1.0)) as f32
                } else {
                    0.0
                },
                if plan.front_to_back {
                    (EYE_EPSILON / (shading.ambient + shading.diffuse).max(1.0)) as f32
                } else {
                    0.0
                },
            ],
            curve_start: start,
            curve_count: count,
            bricks: [
                volume.bricks[0] as u32,
                volume.bricks[1] as u32,
                volume.bricks[2] as u32,
                1,
            ],
            levels: [(1.0 / volume.levels) as f32, 0.0, 0.0, 0.0],
        };
        let zero = job.transfer.curves[3].zero_runs();
        let empty_bricks: Vec<u32> = volume
            .ranges
            .iter()
            .map(|&(lo, hi)| {
                let (lo, hi) = (f64::from(lo), f64::from(hi));
                zero.iter().any(|&(a, b)| a <= lo && hi <= b) as u32
            })
            .collect();
        let u = wgpu::BufferUsages::UNIFORM;
        let s = wgpu::BufferUsages::STORAGE;
        let src = wgpu::BufferUsages::COPY_SRC;
        let dst = wgpu::BufferUsages::COPY_DST;
        let nk = slices.end;
        let frame_buf = self.init("frame", bytemuck::bytes_of(&frame), u);
        let points_buf = self.init("points", bytemuck::cast_slice(&points), s);
        let weights_buf = self.init("weights", bytemuck::cast_slice(&weights), s);
        let empty_buf = self.init("empty", bytemuck::cast_slice(&empty_bricks), s);
        let eye_len = (rect.w * rect.h * 16) as u64;
        let eye_buf = self.buffer("eye", eye_len, s | src | dst);
        let light_len = (res * res * 4) as u64;
        let light_buf = self.init("light", bytemuck::cast_slice(initial), s | src);
        let light_tmp = self.buffer("light_tmp", light_len, s);
        let counts_len = (nk * 4) as u64;
        let counts_buf = self.buffer("counts", counts_len, s | src | dst);
        // Blocks of slices: one slice each with scattering (the blur
        // couples texels slice by slice), else as many as the ring holds.
        let block = if rad > 0 {
            1
        } else {
            (RING_BYTES / (4 * res * res)).clamp(1, MAX_BLOCK)
        };
        // Pass 2's last update feeds none of its slices, and without k_d
        // nothing reads the light buffer.
        let update_end = if !eye {
            slices.end
        } else if shading.diffuse > 0.0 {
            slices.end - 1
        } else {
            slices.start
        };
        let (blo, bhi) = region.world_box(plan.size);
        let blocks: Vec<BlockPlan> = (slices.start..slices.end)
            .step_by(block)
            .map(|k0| {
                let k1 = (k0 + block).min(slices.end);
                let (mut lb, mut eb): (Option<Bounds>, Option<Bounds>) = (None, None);
                for k in k0..k1 {
                    let poly = box_slice_polygon(blo, bhi, plan.h, plan.plane(k));
                    if poly.is_empty() {
                        continue;
                    }
                    let l = bounds_of(poly.iter().map(|&p| plan.light.coords(p)), res, res);
                    lb = hull(lb, l);
                    if eye {
                        let e = match project(plan, &poly) {
                            Some(px) => bounds_of(px.into_iter(), cam.width, cam.height),
                            None => Some(Bounds {
                                x0: 0,
                                x1: cam.width - 1,
                                y0: 0,
                                y1: cam.height - 1,
                            }),
                        };
                        eb = hull(eb, e);
                    }
                }
                // The eye bounds within the framelet, in its own pixels.
                let eb = eb.and_then(|b| {
                    let x0 = b.x0.max(rect.x);
                    let x1 = b.x1.min(rect.x + rect.w - 1);
                    let y0 = b.y0.max(rect.y);
                    let y1 = b.y1.min(rect.y + rect.h - 1);
                    (x0 <= x1 && y0 <= y1).then(|| Bounds {
                        x0: x0 - rect.x,
                        x1: x1 - rect.x,
                        y0: y0 - rect.y,
                        y1: y1 - rect.y,
                    })
                });
                let lb0 = lb.map_or((0, 0), |b| (b.x0, b.y0));
                let eb0 = eb.map_or((0, 0), |b| (b.x0, b.y0));
                BlockPlan {
                    uniform: BlockUniform {
                        c0: plan.plane(k0) as f32,
                        spacing: plan.spacing as f32,
                        k0: k0 as u32,
                        count: (k1 - k0) as u32,
                        updates: update_end.clamp(k0, k1).saturating_sub(k0) as u32,
                        light_i0: lb0.0 as u32,
                        light_j0: lb0.1 as u32,
                        eye_x0: eb0.0 as u32,
                        eye_y0: eb0.1 as u32,
                        pad: [0; 3],
                    },
                    light: lb.map(|b| ((b.x1 - b.x0 + 1) as u32, (b.y1 - b.y0 + 1) as u32)),
                    eye: eb.map(|b| ((b.x1 - b.x0 + 1) as u32, (b.y1 - b.y0 + 1) as u32)),
                }
            })
            .collect();
        let stride = self.slice_stride as usize;
        let mut block_bytes = vec![0u8; blocks.len().max(1) * stride];
        for (n, b) in blocks.iter().enumerate() {
            block_bytes[n * stride..n * stride + std::mem::size_of::<BlockUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&b.uniform));
        }
        let slice_buf = self.init("blocks", &block_bytes, u);
        let ring = self.buffer("ring", (block * res * res * 4) as u64, s);
        let group0 = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &volume.pipelines.layout0,
            entries: &[
                entry(0, &frame_buf),
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&volume.view),
                },
                entry(2, &points_buf),
                entry(3, &eye_buf),
                entry(4, &light_buf),
                entry(5, &light_tmp),
                entry(6, &counts_buf),
                entry(7, &weights_buf),
                entry(8, &ring),
                entry(9, &empty_buf),
            ],
        });
        let group1 = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("slice"),
            layout: &self.layout1,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &slice_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<BlockUniform>() as u64),
                }),
            }],
        });
        let new_encoder = || {
            self.device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("frame"),
                })
        };
        let mut enc = new_encoder();
        enc.clear_buffer(&eye_buf, 0, None);
        enc.clear_buffer(&counts_buf, 0, None);
        let queries = self.timestamps.then(|| {
            self.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("pass"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            })
        });
        // The blocks go to the GPU in chunks, each waited for, so that the
        // frame-cancel switch is looked at every CANCEL_CHECK_BLOCKS blocks.
        let chunks: Vec<&[BlockPlan]> = blocks.chunks(CANCEL_CHECK_BLOCKS).collect();
        let mut cancelled = false;
        for (c, chunk) in chunks.iter().enumerate() {
            if c > 0 {
                self.queue
                    .submit([std::mem::replace(&mut enc, new_encoder()).finish()]);
                self.device
                    .poll(wgpu::PollType::wait_indefinitely())
                    .expect("the GPU finishes a chunk");
                if tvr_frame::frame_cancelled() {
                    cancelled = true;
                    break; // the frame is abandoned
                }
            }
            let last = c + 1 == chunks.len();
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("slices"),
                // The frame's first pass starts the clock, its last one
                // stops it.
                timestamp_writes: queries.as_ref().filter(|_| c == 0 || last).map(|q| {
                    wgpu::ComputePassTimestampWrites {
                        query_set: q,
                        beginning_of_pass_write_index: (c == 0).then_some(0),
                        end_of_pass_write_index: last.then_some(1),
                    }
                }),
            });
            pass.set_bind_group(0, &group0, &[]);
            let all_texels = res.div_ceil(16) as u32;
            for (i, b) in chunk.iter().enumerate() {
                let n = c * CANCEL_CHECK_BLOCKS + i;
                // A block whose slices miss the region draws nothing and
                // leaves the light as it is.
                let Some((li, lj)) = b.light else { continue };
                pass.set_bind_group(1, &group1, &[(n * stride) as u32]);
                pass.set_pipeline(&volume.pipelines.light);
                pass.dispatch_workgroups(li.div_ceil(16), lj.div_ceil(16), 1);
                if let (true, Some((ex, ey))) = (eye, b.eye) {
                    pass.set_pipeline(&volume.pipelines.eye);
                    pass.dispatch_workgroups(ex.div_ceil(8), ey.div_ceil(8), 1);
                }
                if rad > 0 && b.uniform.updates > 0 {
                    pass.set_pipeline(&volume.pipelines.blur_x);
                    pass.dispatch_workgroups(all_texels, all_texels, 1);
                    pass.set_pipeline(&volume.pipelines.blur_y);
                    pass.dispatch_workgroups(all_texels, all_texels, 1);
                }
            }
        }
        // Timings only of a whole frame (with one chunk or none, the
        // queries are written by that pass).
        let queries = queries.filter(|_| !cancelled && !chunks.is_empty());
        let mr = wgpu::BufferUsages::MAP_READ | dst;
        let eye_back = self.buffer("eye_back", eye_len, mr);
        let light_back = self.buffer("light_back", light_len, mr);
        let counts_back = self.buffer("counts_back", counts_len, mr);
        if eye {
            enc.copy_buffer_to_buffer(&eye_buf, 0, &eye_back, 0, eye_len);
        } else {
            enc.copy_buffer_to_buffer(&light_buf, 0, &light_back, 0, light_len);
        }
        enc.copy_buffer_to_buffer(&counts_buf, 0, &counts_back, 0, counts_len);
        let stamps_back = queries.as_ref().map(|q| {
            let resolved = self.buffer("stamps", 16, wgpu::BufferUsages::QUERY_RESOLVE | src);
            let back = self.buffer("stamps_back", 16, mr);
            enc.resolve_query_set(q, 0..2, &resolved, 0);
            enc.copy_buffer_to_buffer(&resolved, 0, &back, 0, 16);
            back
        });
        self.queue.submit([enc.finish()]);
        if let Some(back) = &stamps_back {
            let t: Vec<u64> = bytemuck::pod_collect_to_vec(&self.read(back, 16));
            let ms = t[1].saturating_sub(t[0]) as f64
                * f64::from(self.queue.get_timestamp_period())
                * 1e-6;
            self.gpu_ms.lock().expect("the timings' lock")[eye as usize] = Some(ms);
        }
        let samples: u64 =
            bytemuck::pod_collect_to_vec::<u8, u32>(&self.read(&counts_back, counts_len))
                .iter()
                .map(|&c| u64::from(c))
                .sum();
        if eye {
            let pixels: Vec<Rgba> = bytemuck::pod_collect_to_vec(&self.read(&eye_back, eye_len));
            (Framelet { rect, pixels }, Vec::new(), samples)
        } else {
            let light = bytemuck::pod_collect_to_vec(&self.read(&light_back, light_len));
            (empty, light, samples)
        }
    }
}

impl GpuRenderer {
    /// This GPU's trilinear-sampling rate in samples a second, with the
    /// passes' own sampler on an `n³` volume of the prepared volume's
    /// format: `n = 64` stays in cache, `n = 400` reads from memory. The
    /// median of 5 timed dispatches of 2²⁰ invocations × 256 samples.
    pub fn trilinear_rate(&self, n: usize) -> f64 {
        let format = self
            .volume
            .as_ref()
            .map_or(VolumeFormat::R32Float, |v| v.format);
        let levels = if format == VolumeFormat::R32Float {
            1.0
        } else {
            255.0
        };
        // Smooth data, alike for every format (numerators of `levels`).
        let data: Vec<f32> = (0..n * n * n)
            .map(|i| (((i * 2654435761) % 256) as f64 / levels) as f32)
            .collect();
        let p = self.pipelines(format);
        let (view, _) = self.texture(format, [n; 3], &format.bytes(&data, levels));
        let frame = FrameUniform {
            global: [n as i32, n as i32, n as i32, 0],
            levels: [(1.0 / levels) as f32, 0.0, 0.0, 0.0],
            ..Zeroable::zeroed()
        };
        let (invocations, per) = (1u32 << 20, 256u32);
        let block = BlockUniform {
            count: per,
            ..Zeroable::zeroed()
        };
        let s = wgpu::BufferUsages::STORAGE;
        let frame_buf = self.init(
            "frame",
            bytemuck::bytes_of(&frame),
            wgpu::BufferUsages::UNIFORM,
        );
        let block_buf = self.init(
            "block",
            bytemuck::bytes_of(&block),
            wgpu::BufferUsages::UNIFORM,
        );
        let out = self.buffer("sums", u64::from(invocations) * 16, s);
        // The bindings the ceiling does not use, one small buffer each
        // (a buffer may not be bound read-only and read-write at once).
        let unused: Vec<wgpu::Buffer> = (0..7).map(|_| self.buffer("unused", 16, s)).collect();
        let group0 = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ceiling"),
            layout: &p.layout0,
            entries: &[
                entry(0, &frame_buf),
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                entry(2, &unused[0]),
                entry(3, &out),
                entry(4, &unused[1]),
                entry(5, &unused[2]),
                entry(6, &unused[3]),
                entry(7, &unused[4]),
                entry(8, &unused[5]),
                entry(9, &unused[6]),
            ],
        });
        let group1 = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ceiling block"),
            layout: &self.layout1,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &block_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<BlockUniform>() as u64),
                }),
            }],
        });
        let run = |invocations: u32| -> f64 {
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("ceiling"),
                });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("ceiling"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&p.ceiling);
                pass.set_bind_group(0, &group0, &[]);
                pass.set_bind_group(1, &group1, &[0]);
                pass.dispatch_workgroups(invocations / 64, 1, 1);
            }
            let t = std::time::Instant::now();
            self.queue.submit([enc.finish()]);
            self.device
                .poll(wgpu::PollType::wait_indefinitely())
                .expect("the GPU finishes the ceiling");
            t.elapsed().as_secs_f64()
        };
        // As many invocations as take about 0.1 s (a software adapter is
        // slow), warmed up once, then the median of 5.
        let probe = 1u32 << 14;
        let t = run(probe).max(1e-6);
        let count = ((f64::from(probe) * 0.1 / t) as u32).clamp(probe, invocations) / 64 * 64;
        let mut times: Vec<f64> = (0..5).map(|_| run(count)).collect();
        times.sort_by(f64::total_cmp);
        f64::from(count) * f64::from(per) / times[2]
    }

    /// A 3D texture of `format` and `dims` holding `bytes`, and its texel size.
    fn texture(
        &self,
        format: VolumeFormat,
        dims: [usize; 3],
        bytes: &[u8],
    ) -> (wgpu::TextureView, usize) {
        let texel = bytes.len() / (dims[0] * dims[1] * dims[2]).max(1);
        let size = wgpu::Extent3d {
            width: dims[0] as u32,
            height: dims[1] as u32,
            depth_or_array_layers: dims[2] as u32,
        };
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("densities"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D3,
            format: format.texture(),
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
            texture_binding_view_dimension: None,
        });
        self.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytes,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some((texel * dims[0]) as u32),
                rows_per_image: Some(dims[1] as u32),
            },
            size,
        );
        (
            texture.create_view(&wgpu::TextureViewDescriptor::default()),
            texel,
        )
    }
}

impl RegionRenderer for GpuRenderer {
    fn name(&self) -> &str {
        "gpu"
    }

    fn prepare(&mut self, held: &Held, voxels: Quantised) -> Result<()> {
        let dims = held.dims;
        if let Some(a) = (0..3).find(|&a| dims[a] > self.max_3d as usize) {
            return Err(FileError::usage(format!(
                "the volume's {}x{}x{} voxels do not fit {}: its 3D textures are at most {} voxels a side ({} has {}); use --backend cpu, or more ranks with --decomposition objdiv",
                dims[0], dims[1], dims[2], self.summary.name, self.max_3d,
                ["x", "y", "z"][a], dims[a]
            )));
        }
        // Numerators go up as they are held; f32 densities as the
        // narrowest format that holds them exactly.
        let (format, levels, bytes): (_, _, std::borrow::Cow<'_, [u8]>) = match &voxels {
            Quantised::U8 { q, levels, .. } => (VolumeFormat::R8Uint, *levels, q.as_slice().into()),
            Quantised::U16 { q, levels, .. } => (
                VolumeFormat::R16Uint,
                *levels,
                bytemuck::cast_slice(q.as_slice()).into(),
            ),
            Quantised::F32(d) => {
                let (format, levels) = VolumeFormat::of(&d.data, held.range);
                (format, levels, format.bytes(&d.data, levels).into())
            }
        };
        // Out of GPU memory is one clear error, not the default panic.
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let (view, _) = self.texture(format, dims, &bytes);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(FileError::usage(format!(
                "the volume's {}x{}x{} voxels ({:.1} GiB as {format:?}) do not fit the memory of {}: {e}; use --backend cpu, or more ranks with --decomposition objdiv",
                dims[0],
                dims[1],
                dims[2],
                bytes.len() as f64 / (1u64 << 30) as f64,
                self.summary.name
            )));
        }
        drop(bytes);
        let (bricks, ranges) = brick_ranges(dims, |i| voxels.density(i));
        self.volume = Some(Volume {
            view,
            format,
            levels,
            pipelines: self.pipelines(format),
            bricks,
            ranges,
        });
        Ok(())
    }

    fn transmittance(&self, job: &Job<'_>) -> (Vec<f32>, PassStats) {
        let ones = vec![1.0f32; job.plan.light.res * job.plan.light.res];
        let (_, light, samples) = self.run(job, &ones, false);
        (light, PassStats { samples })
    }

    fn framelet(&self, job: &Job<'_>, initial: &[f32]) -> (Framelet, PassStats) {
        let (framelet, _, samples) = self.run(job, initial, true);
        (framelet, PassStats { samples })
    }
}

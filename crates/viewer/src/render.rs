//! The renderer, independent of egui: lit triangles, lines and points into an offscreen colour
//! and depth target, on any wgpu adapter (lavapipe without a GPU). The window shows its target
//! as an egui texture; headless rendering reads it back into an image.

use crate::scene::{FrameGeometry, Vertex};
use glam::Mat4;

/// Colour format of the target (sRGB, so PNGs look like the window).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

const SHADER: &str = r#"
struct Uniforms { view_proj: mat4x4<f32>, light: vec4<f32> };
@group(0) @binding(0) var<uniform> u: Uniforms;
struct VIn { @location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) colour: vec3<f32> };
struct VOut { @builtin(position) clip: vec4<f32>, @location(0) normal: vec3<f32>, @location(1) colour: vec3<f32> };
@vertex fn vs(v: VIn) -> VOut {
    var o: VOut;
    o.clip = u.view_proj * vec4<f32>(v.pos, 1.0);
    o.normal = v.normal;
    o.colour = v.colour;
    return o;
}
@fragment fn fs_lit(i: VOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    let d = abs(dot(n, u.light.xyz));
    let sky = 0.5 + 0.5 * n.y;
    return vec4<f32>(i.colour * (0.25 + 0.55 * d + 0.2 * sky), 1.0);
}
@fragment fn fs_flat(i: VOut) -> @location(0) vec4<f32> {
    return vec4<f32>(i.colour, 1.0);
}
"#;

pub use crate::error::RenderError;

/// Pipelines and an offscreen target of a given size.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    tri: wgpu::RenderPipeline,
    line: wgpu::RenderPipeline,
    point: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind: wgpu::BindGroup,
    target: Option<Target>,
    /// Which adapter renders ("Vulkan Cpu 'llvmpipe …'").
    pub adapter: String,
    /// Background colour (linear).
    pub background: [f64; 3],
}

struct Target {
    size: (u32, u32),
    colour: wgpu::Texture,
    depth: wgpu::TextureView,
}

impl Renderer {
    /// A renderer on the default adapter (headless).
    pub fn headless() -> Result<Renderer, RenderError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
                .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Renderer::with_device(
            device,
            queue,
            format!("{:?} {:?} '{}'", info.backend, info.device_type, info.name),
        ))
    }

    /// A renderer on an existing device (the window's).
    pub fn with_device(device: wgpu::Device, queue: wgpu::Queue, adapter: String) -> Renderer {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("hoipage"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("uniforms"),
            size: 80,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3];
        let pipeline = |topology, fs: &str| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(fs),
                layout: Some(&pl),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs"),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &attrs,
                    })],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::LessEqual),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let tri = pipeline(wgpu::PrimitiveTopology::TriangleList, "fs_lit");
        let line = pipeline(wgpu::PrimitiveTopology::LineList, "fs_flat");
        let point = pipeline(wgpu::PrimitiveTopology::PointList, "fs_flat");
        Renderer {
            device,
            queue,
            tri,
            line,
            point,
            uniforms,
            bind,
            target: None,
            adapter,
            background: [0.11, 0.12, 0.14],
        }
    }

    fn ensure_target(&mut self, size: (u32, u32)) {
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d {
            width: size.0.max(1),
            height: size.1.max(1),
            depth_or_array_layers: 1,
        };
        let colour = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("colour"),
            size: extent,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let depth = self
            .device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("depth"),
                size: extent,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: DEPTH_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&Default::default());
        self.target = Some(Target {
            size,
            colour,
            depth,
        });
    }

    /// Draws `g` seen through `view_proj` into the target of `size`.
    pub fn draw(&mut self, g: &FrameGeometry, view_proj: Mat4, size: (u32, u32)) {
        self.ensure_target(size);
        let target = self.target.as_ref().expect("target exists");
        let mut u = [0f32; 20];
        u[..16].copy_from_slice(&view_proj.to_cols_array());
        let light = glam::Vec3::new(0.4, 0.8, 0.45).normalize();
        u[16..19].copy_from_slice(&light.to_array());
        self.queue
            .write_buffer(&self.uniforms, 0, bytemuck::cast_slice(&u));
        let buffer = |data: &[Vertex]| -> Option<wgpu::Buffer> {
            if data.is_empty() {
                return None;
            }
            let b = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size: std::mem::size_of_val(data) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.queue.write_buffer(&b, 0, bytemuck::cast_slice(data));
            Some(b)
        };
        let tris = buffer(&g.triangles);
        let lines = buffer(&g.lines);
        let points = buffer(&g.points);
        let view = target.colour.create_view(&Default::default());
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let [r, gr, b] = self.background;
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r,
                            g: gr,
                            b,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_bind_group(0, &self.bind, &[]);
            for (pipeline, buf, n) in [
                (&self.tri, &tris, g.triangles.len()),
                (&self.line, &lines, g.lines.len()),
                (&self.point, &points, g.points.len()),
            ] {
                if let Some(b) = buf {
                    pass.set_pipeline(pipeline);
                    pass.set_vertex_buffer(0, b.slice(..));
                    pass.draw(0..n as u32, 0..1);
                }
            }
        }
        self.queue.submit([enc.finish()]);
    }

    /// The target's colour texture (for the window).
    pub fn texture(&self) -> Option<&wgpu::Texture> {
        self.target.as_ref().map(|t| &t.colour)
    }

    /// The device (for the window).
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// Reads the target back as an RGBA image.
    pub fn read_image(&self) -> Result<image::RgbaImage, RenderError> {
        let target = self.target.as_ref().ok_or(RenderError::NothingDrawn)?;
        let (w, h) = target.size;
        let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: (row * h) as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            target.colour.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buf,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let slice = buf.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::ReadBack(format!("waiting for the GPU: {e}")))?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| RenderError::ReadBack(format!("reading the image back: {e:?}")))?;
        let mut out = image::RgbaImage::new(w, h);
        for y in 0..h {
            let src = &data[(y * row) as usize..(y * row + w * 4) as usize];
            out.as_mut()[(y * w * 4) as usize..((y + 1) * w * 4) as usize].copy_from_slice(src);
        }
        Ok(out)
    }
}

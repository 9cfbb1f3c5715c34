//! What a renderer author copies: your own wgpu device, casteljau tessellating
//! into buffers on it, and your own render pass drawing them — one
//! `multi_draw_indirect` per chunk from GPU-written draw arguments, no read-back
//! of the vertices. Draws a few curves offscreen and writes `own_render_pass.ppm`.
//!
//! `cargo run --release --example own_render_pass`

use casteljau::render::Renderer;
use casteljau::tessellate::gpu::{GpuContext, GpuTessellator, VertexLayout};
use casteljau::{Bezier, Segment, TessellationOptions};

const SHADER: &str = r#"
@vertex
fn vs(@location(0) p: vec2<f32>) -> @builtin(position) vec4<f32> {
    // data in [0, 256]², y down
    return vec4<f32>(p.x / 128.0 - 1.0, 1.0 - p.y / 128.0, 0.0, 1.0);
}
@fragment
fn fs() -> @location(0) vec4<f32> {
    return vec4<f32>(0.1, 0.2, 0.6, 1.0);
}
"#;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Your device (here: the first adapter wgpu finds, from WGPU_BACKEND).
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&Default::default()))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&Default::default()))?;

    // casteljau on it: 2D positions out (8 bytes a vertex).
    let gpu = GpuTessellator::new(GpuContext::from_device(device.clone(), queue.clone()))?
        .with_layout(VertexLayout::Vec2);
    let curves: Vec<Segment> = (0..8)
        .map(|i| {
            let y = 24.0 + 28.0 * i as f64;
            Bezier::from_2d(&[[16.0, y], [96.0, y - 60.0], [160.0, y + 60.0], [240.0, y]])
                .map(Segment::from)
        })
        .collect::<Result<_, _>>()?;
    let tessellation = gpu.tessellate_resident(&curves, &TessellationOptions::new(0.1)?)?;
    // One DrawIndirectArgs per segment, written by the GPU.
    let draw_args = Renderer::new(gpu.context())?.draw_args(&tessellation)?;

    // Your pipeline and pass.
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: None,
        source: wgpu::ShaderSource::Wgsl(SHADER.into()),
    });
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: None,
        layout: None,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: tessellation.layout.stride(),
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x2],
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::LineStrip,
            ..Default::default()
        },
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    let size = wgpu::Extent3d {
        width: 256,
        height: 256,
        depth_or_array_layers: 1,
    };
    let target = device.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = target.create_view(&Default::default());
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 256 * 256 * 4,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: None,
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
        pass.set_pipeline(&pipeline);
        for (chunk, args) in tessellation.chunks.iter().zip(&draw_args) {
            pass.set_vertex_buffer(0, chunk.vertices.slice(..));
            pass.multi_draw_indirect(args, 0, chunk.segment_count as u32);
        }
    }
    encoder.copy_texture_to_buffer(
        target.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(256 * 4),
                rows_per_image: Some(256),
            },
        },
        size,
    );
    queue.submit([encoder.finish()]);

    // Only to show the result: the image read back and written as PPM.
    readback
        .slice(..)
        .map_async(wgpu::MapMode::Read, |r| r.expect("map"));
    device.poll(wgpu::PollType::wait_indefinitely())?;
    let pixels = readback.slice(..).get_mapped_range()?.to_vec();
    let mut ppm = b"P6\n256 256\n255\n".to_vec();
    for p in pixels.chunks(4) {
        ppm.extend_from_slice(&p[..3]);
    }
    std::fs::write("own_render_pass.ppm", ppm)?;
    let inked = pixels.chunks(4).filter(|p| p[0] < 128).count();
    println!(
        "{} curves, {} vertices drawn from the GPU buffers: {inked} pixels inked; wrote own_render_pass.ppm",
        curves.len(),
        tessellation.vertex_count
    );
    Ok(())
}

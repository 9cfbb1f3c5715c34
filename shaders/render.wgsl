// Render pass shaders (src/render/mod.rs): stroke triangles (pixel positions, a
// level per vertex) and hairlines straight from a tessellation's vertex buffer
// (data positions, mapped to pixels here).

struct View {
    // the image in pixels
    size: vec2<f32>,
    // data to pixels (lines only): p · scale + offset
    scale: vec2<f32>,
    offset: vec2<f32>,
    // 1: colour each vertex by its level (strokes)
    by_level: u32,
    _pad: u32,
    color: vec4<f32>,
}

@group(0) @binding(0) var<uniform> view: View;

struct Out {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
}

fn clip(pixel: vec2<f32>) -> vec4<f32> {
    return vec4<f32>(pixel.x / view.size.x * 2.0 - 1.0, 1.0 - pixel.y / view.size.y * 2.0, 0.0, 1.0);
}

// The level colours (a ramp from blue through green to red), cycled past 12.
fn level_color(level: u32) -> vec4<f32> {
    var ramp = array<vec3<f32>, 12>(
        vec3<f32>(0.19, 0.21, 0.58), vec3<f32>(0.16, 0.38, 0.75), vec3<f32>(0.11, 0.56, 0.80),
        vec3<f32>(0.13, 0.69, 0.66), vec3<f32>(0.25, 0.75, 0.45), vec3<f32>(0.50, 0.80, 0.25),
        vec3<f32>(0.75, 0.80, 0.15), vec3<f32>(0.95, 0.75, 0.10), vec3<f32>(0.98, 0.55, 0.10),
        vec3<f32>(0.93, 0.35, 0.12), vec3<f32>(0.82, 0.16, 0.15), vec3<f32>(0.60, 0.05, 0.20),
    );
    return vec4<f32>(ramp[level % 12u], 1.0);
}

@vertex
fn stroke_vertex(@location(0) pixel: vec2<f32>, @location(1) level: u32) -> Out {
    var o: Out;
    o.position = clip(pixel);
    o.color = select(view.color, level_color(level), view.by_level != 0u);
    return o;
}

@vertex
fn line_vertex(@location(0) p: vec2<f32>) -> Out {
    var o: Out;
    o.position = clip(p * view.scale + view.offset);
    o.color = view.color;
    return o;
}

@fragment
fn fill(in: Out) -> @location(0) vec4<f32> {
    return in.color;
}

// Output layout vec2: (x, y), 8 bytes per vertex.
@group(0) @binding(VERTICES) var<storage, read_write> vertices: array<vec2<f32>>;

fn store(i: u32, v: vec4<f32>) {
    vertices[i] = v.xy;
}

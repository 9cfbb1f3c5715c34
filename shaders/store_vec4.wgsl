// Output layout vec4: (x, y, z, t), 16 bytes per vertex.
@group(0) @binding(VERTICES) var<storage, read_write> vertices: array<vec4<f32>>;

fn store(i: u32, v: vec4<f32>) {
    vertices[i] = v;
}

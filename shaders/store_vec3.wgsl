// Output layout vec3: (x, y, z), 12 bytes per vertex, tightly packed.
@group(0) @binding(VERTICES) var<storage, read_write> vertices: array<f32>;

fn store(i: u32, v: vec4<f32>) {
    vertices[3u * i] = v.x;
    vertices[3u * i + 1u] = v.y;
    vertices[3u * i + 2u] = v.z;
}

// Emit pass: vertices (x, y, z, t) evaluated from the power coefficients by
// Horner's rule, t_k = k / pieces, plus each segment's range. Three thread
// mappings; the tessellator uses `emit_per_segment` (the benches compare them).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> segments: array<Segment>;
@group(0) @binding(2) var<storage, read> coefficients: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> counts: array<u32>;
@group(0) @binding(4) var<storage, read> levels: array<u32>;
@group(0) @binding(5) var<storage, read> offsets: array<u32>;
@group(0) @binding(6) var<storage, read_write> vertices: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> ranges: array<Range>;

// The power coefficients of a segment, right-aligned in 8 slots: slot 7 − k
// holds the coefficient of t^k, the slots above the degree are zero (0·t + 0 is
// exact, so Horner over the slots equals Horner over n + 1 coefficients). Every
// index is a constant after unrolling, so the slots stay in registers.
struct Power {
    c: array<vec3<f32>, 8>,
    // degree ≤ 3: only slots 4..7 are evaluated
    cubic: bool,
}

fn load_power(segment: Segment) -> Power {
    var p: Power;
    let n = segment.info & 0xffu;
    // the constant term is the last coefficient
    let constant = segment.first_point + n;
    for (var k = 0u; k < 8u; k += 1u) {
        if k <= n {
            p.c[7u - k] = coefficients[constant - k].xyz;
        } else {
            p.c[7u - k] = vec3<f32>(0.0);
        }
    }
    p.cubic = n <= 3u;
    return p;
}

fn eval_power(p: Power, t: f32) -> vec3<f32> {
    if p.cubic {
        return ((p.c[4] * t + p.c[5]) * t + p.c[6]) * t + p.c[7];
    }
    var acc = p.c[0];
    for (var j = 1u; j < 8u; j += 1u) {
        acc = acc * t + p.c[j];
    }
    return acc;
}

// Ranges are indexed within the window; `first` is the window-local first vertex.
fn write_range(local: u32, index: u32, first: u32, count: u32) {
    ranges[local] = Range(params.vertex_base + first, count, levels[index], 0u);
}

// One invocation per segment, looping over its vertices.
@compute @workgroup_size(64)
fn emit_per_segment(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let local = linear_index(gid, groups);
    if local >= params.segment_count {
        return;
    }
    let index = params.segment_start + local;
    let segment = segments[index];
    let count = counts[index];
    let first = offsets[index] - params.vertex_start;
    write_range(local, index, first, count);
    let p = load_power(segment);
    // t = k·(1/pieces): exact for pow2 (1/2^L is exact); in exact mode within two
    // roundings of k/pieces. A product per vertex instead of a division.
    let step = 1.0 / f32(count - 1u);
    for (var k = 0u; k < count; k += 1u) {
        let t = f32(k) * step;
        vertices[first + k] = vec4<f32>(segment.origin + eval_power(p, t), t);
    }
}

const GROUP: u32 = 8u;

// GROUP invocations per segment, each taking every GROUP-th vertex.
@compute @workgroup_size(64)
fn emit_grouped(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let invocation = linear_index(gid, groups);
    let local = invocation / GROUP;
    let lane = invocation % GROUP;
    if local >= params.segment_count {
        return;
    }
    let index = params.segment_start + local;
    let segment = segments[index];
    let count = counts[index];
    let first = offsets[index] - params.vertex_start;
    if lane == 0u {
        write_range(local, index, first, count);
    }
    let p = load_power(segment);
    // t = k·(1/pieces): exact for pow2 (1/2^L is exact); in exact mode within two
    // roundings of k/pieces. A product per vertex instead of a division.
    let step = 1.0 / f32(count - 1u);
    for (var k = lane; k < count; k += GROUP) {
        let t = f32(k) * step;
        vertices[first + k] = vec4<f32>(segment.origin + eval_power(p, t), t);
    }
}

// One invocation per vertex; the segment is found by binary search in the
// offsets. `params.vertex_total` is the chunk's vertex total; a 2D dispatch covers
// totals above 65535 workgroups.
@compute @workgroup_size(64)
fn emit_per_vertex(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let v = linear_index(gid, groups);
    if v >= params.vertex_total {
        return;
    }
    // the window's last segment whose first vertex is at or before v
    // (counts are ≥ 2, so the offsets increase strictly)
    let global = v + params.vertex_start;
    var lo = params.segment_start;
    var hi = params.segment_start + params.segment_count;
    while hi - lo > 1u {
        let mid = (lo + hi) / 2u;
        if offsets[mid] <= global {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let index = lo;
    let segment = segments[index];
    let count = counts[index];
    let first = offsets[index] - params.vertex_start;
    let k = v - first;
    if k == 0u {
        write_range(index - params.segment_start, index, first, count);
    }
    let p = load_power(segment);
    let t = f32(k) * (1.0 / f32(count - 1u));
    vertices[v] = vec4<f32>(segment.origin + eval_power(p, t), t);
}

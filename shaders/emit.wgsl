// Emit pass: vertices (x, y, z, t), stored by `store` in the output layout
// (shaders/store_vec4.wgsl, store_vec3.wgsl or store_vec2.wgsl, prepended, with
// the segments' `load_segment` and the control points' `point` from
// shaders/points_xyz.wgsl, or points_xy.wgsl for vec2 and planar chunks; and
// shaders/placement.wgsl) by de Casteljau's algorithm in f32 on the control
// points relative to the segment's origin, plus each segment's range
// (DESIGN.md §6.4). The parameters are k/N rounded to the nearest multiple of
// 2^-24 in integer arithmetic (src/tessellate/budget.rs `parameter` mirrors it),
// so t and 1 − t are exact and every de Casteljau step is a convex combination
// with two roundings: the error bound the count pass budgets. The first and last
// vertex are the segment's end points as written (t = 0 and 1 exactly). Three
// thread mappings; the tessellator uses `emit_per_segment` (the benches compare
// them). Segments of other degrees than 3 take `emit_other_degrees`, from
// shaders/emit_degrees_any.wgsl, or from emit_degrees_low.wgsl (lines and
// quadratics only, no function-local arrays) for batches of degree 3 at most,
// which is all that SVG and fonts hold, or from emit_degrees_cubic.wgsl (none)
// for batches of cubics alone. Adaptive mode's placed parameters come
// from shaders/emit_placed.wgsl, appended for adaptive mode's pipelines only; the
// pow2/exact pipelines append shaders/emit_uniform.wgsl, whose stubs keep the
// placement's function-local arrays out of them (on lavapipe they cost every
// invocation, used or not: about a third of the pass).

@group(0) @binding(0) var<uniform> params: Params;
// Bindings 1 and 2, the segments and their control points: shaders/input.wgsl,
// read through `load_segment` and `point` (shaders/points_xyz.wgsl or
// points_xy.wgsl).
// Bindings 3 and 5, each segment's vertex count and first vertex:
// shaders/segment_texels.wgsl. Each segment's level, as the count wrote it, in
// an R32Uint copy made after the scan, laid out as shaders/input.wgsl's
// (src/tessellate/gpu/textures.rs `SegmentTexels`).
@group(0) @binding(9) var level_texels: texture_2d<u32>;
// (Binding 4, adaptive mode's pipelines only: each segment's placement, as the
// count wrote it, in a texture: shaders/emit_placed.wgsl.)

fn level_of(i: u32) -> u32 {
    return textureLoad(level_texels, texel_coords(i), 0).x;
}
// Each segment's `Range`, stored as one vec4 (one store, not four).
@group(0) @binding(7) var<storage, read_write> ranges: array<vec4<u32>>;
// The count's status, copied into a uniform buffer after the scan: the chunk's
// scanned vertex total, then the first segment over max_level and the first too
// fine for f32 (0xffffffff: none). (On lavapipe a storage load costs every lane,
// even at one address for all: the three words read from the storage buffer cost
// the speculative emit a quarter of its time.)
@group(0) @binding(8) var<uniform> status: vec4<u32>;

// The written parameter of vertex k of `pieces` of segment `index` (2^-24 units).
fn parameter_of(index: u32, k: u32, pieces: u32) -> u32 {
    if is_placed(index) {
        return placed_parameter_of(index, k, pieces);
    }
    return uniform_parameter(k, pieces);
}

// Whether a speculative emit gives up: the chunk does not fit the buffer held,
// or the count refused a segment (its count is 0: the call fails anyway).
fn gives_up() -> bool {
    return params.speculative != 0u
        && (status.x > params.vertex_capacity || status.y != 0xffffffffu || status.z != 0xffffffffu);
}

const GRID_ONE: u32 = 16777216u;
const GRID: f32 = 0x1p-24f;

// The uniform parameters of `pieces` pieces, vertex by vertex from k = 1: k·2^24 /
// pieces as its whole part q and its remainder r (exactly, in integers), written
// rounded to nearest, halves up (src/tessellate/budget.rs `parameter`).
struct Steps {
    q: u32,
    r: u32,
    step_q: u32,
    step_r: u32,
    pieces: u32,
}

fn first_step(pieces: u32) -> Steps {
    let step_q = GRID_ONE / pieces;
    let step_r = GRID_ONE % pieces;
    return Steps(step_q, step_r, step_q, step_r, pieces);
}

// The current vertex's parameter.
fn step_t(s: Steps) -> f32 {
    return f32(s.q + select(0u, 1u, 2u * s.r >= s.pieces)) * GRID;
}

fn next_step(s: Steps) -> Steps {
    var n = s;
    n.q += s.step_q;
    n.r += s.step_r;
    if n.r >= s.pieces {
        n.r -= s.pieces;
        n.q += 1u;
    }
    return n;
}

// A segment's control points (relative), in registers for the cubic path.
struct Curve {
    p: array<vec3<f32>, 8>,
    n: u32,
    origin: vec3<f32>,
}

fn load_curve(segment: Segment) -> Curve {
    var c: Curve;
    c.n = segment.info & 0xffu;
    c.origin = segment.origin;
    // Straight-line loads (no loop: see de_casteljau); slots past the degree zero.
    let b = segment.first_point;
    c.p[0] = point(b);
    c.p[1] = point(b + 1u);
    if c.n >= 2u {
        c.p[2] = point(b + 2u);
    }
    if c.n >= 3u {
        c.p[3] = point(b + 3u);
    }
    if c.n >= 4u {
        c.p[4] = point(b + 4u);
    }
    if c.n >= 5u {
        c.p[5] = point(b + 5u);
    }
    if c.n >= 6u {
        c.p[6] = point(b + 6u);
    }
    if c.n >= 7u {
        c.p[7] = point(b + 7u);
    }
    return c;
}

// Q(t) − origin by de Casteljau, s = 1 − t (exact on the grid).
fn de_casteljau(c: Curve, t: f32) -> vec3<f32> {
    let s = 1.0 - t;
    if c.n == 2u {
        let a = s * c.p[0] + t * c.p[1];
        let b = s * c.p[1] + t * c.p[2];
        return s * a + t * b;
    }
    if c.n == 1u {
        return s * c.p[0] + t * c.p[1];
    }
    // Degree 4–7: whole rows of the triangle, straight-line code (no loops: lavapipe
    // ends an invocation's loops after 65535 iterations in all). After r rows,
    // q[0..=n−r] are the triangle's; the slots past them are never read by q[0].
    var q = de_casteljau_row(de_casteljau_row(c.p, s, t), s, t);
    q = de_casteljau_row(de_casteljau_row(q, s, t), s, t);
    if c.n >= 5u {
        q = de_casteljau_row(q, s, t);
    }
    if c.n >= 6u {
        q = de_casteljau_row(q, s, t);
    }
    if c.n >= 7u {
        q = de_casteljau_row(q, s, t);
    }
    return q[0];
}

// One row of de Casteljau's triangle over all eight slots.
fn de_casteljau_row(q: array<vec3<f32>, 8>, s: f32, t: f32) -> array<vec3<f32>, 8> {
    return array<vec3<f32>, 8>(
        s * q[0] + t * q[1],
        s * q[1] + t * q[2],
        s * q[2] + t * q[3],
        s * q[3] + t * q[4],
        s * q[4] + t * q[5],
        s * q[5] + t * q[6],
        s * q[6] + t * q[7],
        q[7],
    );
}

// A cubic's point at t (absolute), the triangle inline: what every mapping uses.
fn cubic_point(origin: vec3<f32>, p0: vec3<f32>, p1: vec3<f32>, p2: vec3<f32>, p3: vec3<f32>, t: f32) -> vec3<f32> {
    let s = 1.0 - t;
    let a = s * p0 + t * p1;
    let m = s * p1 + t * p2;
    let d = s * p2 + t * p3;
    let am = s * a + t * m;
    let md = s * m + t * d;
    return origin + (s * am + t * md);
}

// A cubic segment's origin and control points (relative to it), loaded once for
// the vertices of a per-segment loop (`cubic_vertex`).
struct Cubic {
    origin: vec3<f32>,
    p0: vec3<f32>,
    p1: vec3<f32>,
    p2: vec3<f32>,
    p3: vec3<f32>,
}

fn load_cubic(segment: Segment) -> Cubic {
    let p = points4(segment.first_point);
    return Cubic(segment.origin, p.p0, p.p1, p.p2, p.p3);
}

// The cubic's vertex at t: its point (as `cubic_point`) and t.
fn cubic_vertex(c: Cubic, t: f32) -> vec4<f32> {
    return vec4<f32>(cubic_point(c.origin, c.p0, c.p1, c.p2, c.p3, t), t);
}

// Vertex k of `pieces`, `fixed` its parameter in units of 2^-24.
fn vertex(segment: Segment, c: Curve, k: u32, pieces: u32, fixed: u32) -> vec4<f32> {
    if k == 0u {
        return vec4<f32>(segment.start, 0.0);
    }
    if k >= pieces {
        return vec4<f32>(segment.end, 1.0);
    }
    let t = f32(fixed) * GRID;
    if c.n == 3u {
        return vec4<f32>(cubic_point(c.origin, c.p[0], c.p[1], c.p[2], c.p[3], t), t);
    }
    return vec4<f32>(c.origin + de_casteljau(c, t), t);
}

// Ranges are indexed within the window; `first` is the window-local first vertex.
fn write_range(local: u32, index: u32, first: u32, count: u32) {
    ranges[local] = vec4<u32>(params.vertex_base + first, count, level_of(index), 0u);
}

// One invocation per segment, looping over its vertices; the parameter advances
// by whole and fractional steps of 2^24 / pieces in integers.
@compute @workgroup_size(64)
fn emit_per_segment(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    if gives_up() {
        return;
    }
    let local = linear_index(gid, groups);
    if local >= params.segment_count {
        return;
    }
    let index = params.segment_start + local;
    let segment = load_segment(index);
    let count = count_of(index);
    let first = offset_of(index) - params.vertex_start;
    write_range(local, index, first, count);
    // A refused segment (count 0) writes nothing.
    if count < 2u || !fits(first, count) {
        return;
    }
    let pieces = count - 1u;
    store(first, vec4<f32>(segment.start, 0.0));
    store(first + pieces, vec4<f32>(segment.end, 1.0));
    if is_placed(index) {
        emit_placed(segment, index, first, pieces);
        return;
    }
    // (A batch of cubics alone skips the test and the load of the degree: on
    // lavapipe, about 5 % of the vec2 pass on 1M cubics.)
    if !CUBICS_ONLY && (segment.info & 0xffu) != 3u {
        emit_other_degrees(segment, first, pieces);
        return;
    }
    // Cubics, the common case: the points in registers, the triangle inline.
    let c = load_cubic(segment);
    var steps = first_step(pieces);
    for (var k = 1u; k < pieces; k += 1u) {
        store(first + k, cubic_vertex(c, step_t(steps)));
        steps = next_step(steps);
    }
}

const GROUP: u32 = 8u;

// GROUP invocations per segment, each taking every GROUP-th vertex.
@compute @workgroup_size(64)
fn emit_grouped(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    if gives_up() {
        return;
    }
    let invocation = linear_index(gid, groups);
    let local = invocation / GROUP;
    let lane = invocation % GROUP;
    if local >= params.segment_count {
        return;
    }
    let index = params.segment_start + local;
    let segment = load_segment(index);
    let count = count_of(index);
    let first = offset_of(index) - params.vertex_start;
    if lane == 0u {
        write_range(local, index, first, count);
    }
    if count < 2u || !fits(first, count) {
        return;
    }
    let c = load_curve(segment);
    let pieces = count - 1u;
    for (var k = lane; k < count; k += GROUP) {
        store(first + k, vertex(segment, c, k, pieces, parameter_of(index, k, pieces)));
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
    if gives_up() {
        return;
    }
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
        if offset_of(mid) <= global {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let index = lo;
    let segment = load_segment(index);
    let count = count_of(index);
    let first = offset_of(index) - params.vertex_start;
    let k = v - first;
    if k == 0u {
        write_range(index - params.segment_start, index, first, count);
    }
    if count < 2u || !fits(first, count) {
        return;
    }
    let c = load_curve(segment);
    let pieces = count - 1u;
    store(v, vertex(segment, c, k, pieces, parameter_of(index, k, pieces)));
}

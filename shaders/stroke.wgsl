// Stroke expansion: the polylines of one chunk of a resident tessellation turned
// into triangles of a given width, in output pixels (src/render/mod.rs;
// shaders/ranges.wgsl is prepended).
//
// Output: a triangle list, three u32 per vertex (x and y as f32 bits, the
// segment's level), for one part of the chunk (StrokeParams). Vertex v owns 12
// output vertices: the quad of its chord to v + 1 (6) and the join at v between
// its two chords (6: a miter as two triangles, or a bevel as one). Segment s
// owns 48 more, after the part's vertices': its start (24: the join with the
// segment it continues, or the start cap) and its end cap (24, unused where a
// segment continues it). Caps: butt (nothing), square (a quad of half the width
// past the end), round (a fan of 8 triangles). Slots a piece does not
// use are degenerate triangles at one point (no pixels). Zero-length chords have
// no direction: their quads, joins and caps are left degenerate, so no NaN is
// ever written; but a segment that is one point throughout is capped: along the
// x axis where it is a path of its own, as SVG caps a zero-length subpath (a dot,
// or a square), and along the chord beside it at the end of a longer path.

struct StrokeParams {
    // vertices of the chunk, and segments
    vertex_count: u32,
    segment_count: u32,
    // f32 per input vertex (4, 3 or 2)
    components: u32,
    // 0 = miter (bevel past the limit), 1 = bevel
    join: u32,
    // 0 = butt, 1 = square, 2 = round
    cap: u32,
    miter_limit: f32,
    half_width: f32,
    _pad: u32,
    // data to pixels: p · scale + offset
    scale: vec2<f32>,
    offset: vec2<f32>,
    // The part of the chunk this dispatch writes (a chunk's stroke larger than
    // one buffer holds is written in parts, each into a buffer of its own): the
    // slots of vertices first_vertex .. first_vertex + part_vertices, then those
    // of segments first_segment .. first_segment + part_segments, from slot 0.
    // Each piece still reads the whole chunk (its neighbours, the segment it
    // continues), so the parts together are the chunk's stroke in one.
    first_vertex: u32,
    part_vertices: u32,
    first_segment: u32,
    part_segments: u32,
}

@group(0) @binding(0) var<uniform> params: StrokeParams;
@group(0) @binding(1) var<storage, read> vertices: array<f32>;
@group(0) @binding(2) var<storage, read> ranges: array<Range>;
// per segment: the chunk-local index of the segment whose last vertex its first
// continues (0xffffffff: it starts a path), and 1 where another continues it
@group(0) @binding(3) var<storage, read> joins: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> out: array<u32>;

const VERTEX_SLOTS: u32 = 12u;
const CAP_SLOTS: u32 = 24u;

fn point(i: u32) -> vec2<f32> {
    let c = params.components;
    return vec2<f32>(vertices[c * i], vertices[c * i + 1u]) * params.scale + params.offset;
}

fn put(slot: u32, p: vec2<f32>, level: u32) {
    out[3u * slot] = bitcast<u32>(p.x);
    out[3u * slot + 1u] = bitcast<u32>(p.y);
    out[3u * slot + 2u] = level;
}

fn triangle(slot: u32, a: vec2<f32>, b: vec2<f32>, c: vec2<f32>, level: u32) {
    put(slot, a, level);
    put(slot + 1u, b, level);
    put(slot + 2u, c, level);
}

// `n` slots at one point.
fn degenerate(slot: u32, n: u32, p: vec2<f32>, level: u32) {
    for (var i = 0u; i < n; i += 1u) {
        put(slot + i, p, level);
    }
}

// The unit direction from a to b, or zero for a zero-length chord.
fn direction(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let d = b - a;
    let len = length(d);
    if !(len > 0.0) || !(len < 3.0e38) {
        return vec2<f32>(0.0);
    }
    return d / len;
}

fn left(d: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(-d.y, d.x);
}

// The quad of chord a–b (6 slots).
fn chord(slot: u32, a: vec2<f32>, b: vec2<f32>, level: u32) {
    let n = left(direction(a, b)) * params.half_width;
    triangle(slot, a + n, a - n, b + n, level);
    triangle(slot + 3u, b + n, a - n, b - n, level);
}

// The join at p between chords a–p and p–b (6 slots).
fn join(slot: u32, a: vec2<f32>, p: vec2<f32>, b: vec2<f32>, level: u32) {
    let d0 = direction(a, p);
    let d1 = direction(p, b);
    if all(d0 == vec2<f32>(0.0)) || all(d1 == vec2<f32>(0.0)) {
        degenerate(slot, 6u, p, level);
        return;
    }
    let n0 = left(d0);
    let n1 = left(d1);
    // The outer side is opposite the turn.
    let turn = d0.x * d1.y - d0.y * d1.x;
    let s = select(1.0, -1.0, turn > 0.0);
    let h = params.half_width;
    let o0 = p + s * h * n0;
    let o1 = p + s * h * n1;
    let cosine = dot(n0, n1);
    // miter length / stroke width = 1 / cos(θ/2), θ the angle between the normals
    let half = 1.0 + cosine;
    if params.join == 0u && half > 1.0e-6 && 2.0 <= params.miter_limit * params.miter_limit * half {
        let m = p + s * h * (n0 + n1) / half;
        triangle(slot, p, o0, m, level);
        triangle(slot + 3u, p, m, o1, level);
        return;
    }
    triangle(slot, p, o0, o1, level);
    degenerate(slot + 3u, 3u, p, level);
}

// The cap at p of a polyline leaving p in direction d, away from the line
// (CAP_SLOTS slots).
fn cap(slot: u32, p: vec2<f32>, d: vec2<f32>, level: u32) {
    if all(d == vec2<f32>(0.0)) || params.cap == 0u {
        degenerate(slot, CAP_SLOTS, p, level);
        return;
    }
    let h = params.half_width;
    let n = left(d) * h;
    if params.cap == 1u {
        let e = d * h;
        triangle(slot, p + n, p - n, p + n + e, level);
        triangle(slot + 3u, p + n + e, p - n, p - n + e, level);
        degenerate(slot + 6u, CAP_SLOTS - 6u, p, level);
        return;
    }
    // Round: a half disc from n through d to −n, 8 triangles.
    for (var i = 0u; i < 8u; i += 1u) {
        let a0 = 3.14159265 * f32(i) / 8.0;
        let a1 = 3.14159265 * f32(i + 1u) / 8.0;
        let q0 = p + n * cos(a0) + d * h * sin(a0);
        let q1 = p + n * cos(a1) + d * h * sin(a1);
        triangle(slot + 3u * i, p, q0, q1, level);
    }
}

@compute @workgroup_size(64)
fn stroke(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = linear_index(gid, groups);
    if i < params.part_vertices {
        // The segment whose vertices hold v: the last whose first is at or before it.
        let v = params.first_vertex + i;
        var lo = 0u;
        var hi = params.segment_count;
        while hi - lo > 1u {
            let mid = (lo + hi) / 2u;
            if ranges[mid].first <= v {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let r = ranges[lo];
        let k = v - r.first;
        let slot = VERTEX_SLOTS * i;
        let p = point(v);
        if k + 1u < r.count {
            chord(slot, p, point(v + 1u), r.level);
        } else {
            degenerate(slot, 6u, p, r.level);
        }
        if k > 0u && k + 1u < r.count {
            join(slot + 6u, point(v - 1u), p, point(v + 1u), r.level);
        } else {
            degenerate(slot + 6u, 6u, p, r.level);
        }
        return;
    }
    let part_s = i - params.part_vertices;
    if part_s >= params.part_segments {
        return;
    }
    let s = params.first_segment + part_s;
    let r = ranges[s];
    let slot = VERTEX_SLOTS * params.part_vertices + 2u * CAP_SLOTS * part_s;
    let p0 = point(r.first);
    let p1 = point(r.first + 1u);
    let j = joins[s];
    let last = r.first + r.count - 1u;
    let pn = point(last);
    // A segment that is one point throughout has no direction of its own. A path
    // of its own (a zero-length subpath, as SVG's `M x y L x y`) is capped along
    // the x axis, its start toward −x and its end toward +x, so that round caps
    // make a disc of the width and square caps a square, as SVG draws a
    // zero-length subpath's caps. At the end of a longer path, it caps the path
    // along the chord beside it: its end along the last chord of the segment it
    // continues, its start against the first of the one that continues it.
    var still = true;
    for (var k = 1u; k < r.count && still; k += 1u) {
        still = all(point(r.first + k) == p0);
    }
    var start_d = direction(p1, p0);
    var end_d = direction(point(last - 1u), pn);
    if still {
        if j.x >= params.segment_count && j.y == 0u {
            start_d = vec2<f32>(-1.0, 0.0);
            end_d = vec2<f32>(1.0, 0.0);
        } else if j.x < params.segment_count {
            let before = ranges[j.x];
            let b = before.first + before.count;
            end_d = direction(point(b - 2u), point(b - 1u));
        } else if s + 1u < params.segment_count && joins[s + 1u].x == s {
            let next = ranges[s + 1u];
            start_d = direction(point(next.first + 1u), point(next.first));
        }
    }
    if j.x < params.segment_count {
        let before = ranges[j.x];
        join(slot, point(before.first + before.count - 2u), p0, p1, r.level);
        degenerate(slot + 6u, CAP_SLOTS - 6u, p0, r.level);
    } else {
        cap(slot, p0, start_d, r.level);
    }
    if j.y != 0u {
        degenerate(slot + CAP_SLOTS, CAP_SLOTS, pn, r.level);
    } else {
        cap(slot + CAP_SLOTS, pn, end_d, r.level);
    }
}

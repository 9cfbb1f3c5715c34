// Count pass: for each segment (four an invocation in exact and pow2 mode,
// `count_quads`; one in adaptive mode, `count`) the bound on max|Q''| and the f32
// error bound of its written vertices, the level and the vertex count (DESIGN.md
// §5). Mirrored step for step in f64 by src/tessellate/budget.rs (`bound`,
// `count`): change both together.

struct Status {
    // written by the scan pass
    total: u32,
    // least index of a segment that needs more than max_level (0xffffffff: none)
    first_exceeding: atomic<u32>,
    // least index of a segment whose error bound reaches the tolerance
    first_too_fine: atomic<u32>,
    // the largest vertex count of one segment, written by the scan's first level
    // (the host picks the emit mapping: lavapipe ends an invocation's loops after
    // 65535 iterations)
    max_count: atomic<u32>,
}

// The pipeline's specialization, pipeline-overridable constants set when the host
// builds it (src/tessellate/gpu/passes.rs `Kernel::Count`): the subdivision mode
// (0 pow2, 1 exact, 2 adaptive) and where the count takes the bounds below from
// (0 computes them from the points, 1 loads them, packed with the segments). As
// constants, the other cases' branches are not in the pipeline:
// lavapipe (Mesa 22) behaves as if it runs both sides of every branch, masked, so
// that a count over stored bounds cost what a count computing them did.
override MODE: u32 = 1u;
override BOUNDS: u32 = 0u;
// And the degrees the chunk holds (0 cubics alone, 1 degree 3 at most, 2 any:
// src/tessellate/gpu/shaders.rs `Degrees`): for cubics alone, the general degree's
// loops (and in adaptive mode the quadratics' arithmetic) are not in it either.
override DEGREES: u32 = 2u;

// Whether a segment of degree n is taken as a cubic.
fn is_cubic(n: u32) -> bool {
    return DEGREES == 0u || n == 3u;
}

@group(0) @binding(0) var<uniform> params: Params;
// Bindings 1 and 2, the segments and their control points: shaders/input.wgsl.
@group(0) @binding(3) var<storage, read_write> counts: array<u32>;
// The same buffer, four counts to a vector, as exact and pow2 mode's count
// (`count_quads`) stores them: a separate binding of its pipeline, not a write
// to one component of a vector (which a compiler may make a read, an insertion
// and a write of the whole vector, racing with the invocations that write the
// other three).
@group(0) @binding(9) var<storage, read_write> count_quads_out: array<vec4<u32>>;
// Each segment's level; in adaptive mode also, from params.placement_base, its
// placement (PLACEMENT_WORDS words, shaders/placement.wgsl).
@group(0) @binding(4) var<storage, read_write> levels: array<u32>;
@group(0) @binding(5) var<storage, read_write> status: Status;
// Per segment, the tolerance-independent part of the bound, as u32 words (the
// packed word would be a subnormal f32, which an implementation may flush): the
// scale exponent e + 1024 and the degree << 16; then as f32 bits the bound on
// max|Q''| in units of 2^e, R in units of 2^e, and the origin's rounding term
// (BOUNDS 1: packed with the segments on the host, src/tessellate/gpu/layout.rs
// `stored_bound`, this pass's formulas in f64 rounded to f32 once each), one
// texel per segment, laid out as shaders/input.wgsl's.
@group(0) @binding(6) var bound_texels: texture_2d<u32>;

// Unit roundoff of f32.
const U: f32 = 0x1p-24f;
// Relative margin on every bound computed here (their f32 rounding is a few U).
const MARGIN: f32 = 1.0009765625;
// Absolute slack for subnormals flushed to zero.
const SLACK: f32 = 0x1p-120f;
// Margin on the scaled tolerance and the ratio (f32 subtraction, division).
const RATIO_MARGIN: f32 = 0x1p-20f;
// Parameters are written on a 2^-24 grid.
const GRID: f32 = 0x1p-24f;

// 2^e exactly, for 0 ≤ e ≤ 127 (built from the exponent bits: WGSL's exp2 is
// not required to be exact).
fn pow2(e: u32) -> f32 {
    return bitcast<f32>((127u + e) << 23u);
}

// The exponent e of m = f·2^e, f ∈ [0.5, 1), for finite m > 0 (frexp's), from the
// bits; subnormals count as 2^-126 (scaling them by 2^126 stays exact).
fn exponent_of(m: f32) -> i32 {
    return max(i32((bitcast<u32>(m) >> 23u) & 0xffu), 1) - 126;
}

// x·2^e in two exact steps: some implementations compute ldexp as x·2^e with 2^e
// itself in f32, which flushes 2^-128 to zero; each half-step stays normal. (Not
// as x·2^h·2^(e−h) with the powers built from bits, though that is faster on
// lavapipe: a compiler allowed fast math, as Metal's default is, may regroup the
// product to x·2^e and flush 2^e.)
fn scale(x: f32, e: i32) -> f32 {
    let h = e / 2;
    return ldexp(ldexp(x, h), e - h);
}

fn scale3(v: vec3<f32>, e: i32) -> vec3<f32> {
    let h = e / 2;
    return ldexp(ldexp(v, vec3<i32>(h)), vec3<i32>(e - h));
}

// The Euclidean norm without overflow or underflow in the squares (scaled by a
// power of two first); infinite only when the norm itself exceeds f32.
fn norm(v: vec3<f32>) -> f32 {
    let m = max(max(abs(v.x), abs(v.y)), abs(v.z));
    if !(m > 0.0) {
        return 0.0;
    }
    let e = exponent_of(m);
    return scale(length(scale3(v, -e)), e);
}

// The largest |coordinate| of p.
fn largest(p: vec3<f32>) -> f32 {
    let a = abs(p);
    return max(max(a.x, a.y), a.z);
}

// The least L ≥ 0 with 4^L ≥ r, from the bits (no log2, no loops): r ∈ (1,
// 2^120] is normal, r = (1 + m/2^23)·2^b, so the least k with 2^k ≥ r is b for
// m = 0 and b + 1 otherwise, and 4^L ≥ r exactly when 2L ≥ k
// (src/tessellate/mod.rs `level_for_ratio`).
fn level_for(r: f32) -> u32 {
    if !(r > 1.0) {
        return 0u;
    }
    if r > pow2(120u) {
        return 64u;
    }
    let bits = bitcast<u32>(r);
    let k = ((bits >> 23u) & 0xffu) - 127u + select(0u, 1u, (bits & 0x7fffffu) != 0u);
    return (k + 1u) / 2u;
}

// Whether N pieces fit: with parameters rounded to the 2^-24 grid a piece is at
// most 1/N + 2^-24 long, so N² ≥ r·(1 + N·2^-24)² is needed.
fn exact_fits(n: u32, r: f32) -> bool {
    let f = f32(n);
    let stretch = 1.0 + f * GRID;
    return f * f >= r * stretch * stretch;
}

// The least N ≥ 1 that fits, or 0 when none up to 2^24 does.
fn exact_pieces(r: f32) -> u32 {
    if !(r > 0.0) {
        return 1u;
    }
    let s = sqrt(r);
    let shrink = 1.0 - s * GRID;
    if !(shrink > 0.0) {
        return 0u;
    }
    var n = u32(clamp(ceil(s / shrink), 1.0, 16777217.0));
    for (var i = 0u; i < 8u && n > 1u && exact_fits(n - 1u, r); i += 1u) {
        n -= 1u;
    }
    for (var i = 0u; i < 8u && !exact_fits(n, r); i += 1u) {
        n += 1u;
    }
    if n > 16777216u || !exact_fits(n, r) {
        return 0u;
    }
    return n;
}

// What adaptive mode's count returns for a segment it leaves to a later pass
// (shaders/adaptive.wgsl): its level and placement words are written, not its
// count (after the second round, the count's word holds the next round's state).
const DEFERRED: u32 = 0xffffffffu;

// The rounds of adaptive mode's placement one count runs (shaders/adaptive.wgsl
// `adaptive_placement`): from `first` (0: from the density; with `resume`, from
// the state round first − 1 stored) to `last`. Constants in each entry point but
// the last pass's `first`, so that lavapipe (which runs both sides of a branch)
// runs only the code of its own case.
struct Rounds {
    first: u32,
    last: u32,
    resume: bool,
}

// The first count: the first round, up to the first piece that fails.
const FIRST_COUNT: Rounds = Rounds(0u, 0u, false);

// No barrier and no atomic but on a refusal: the largest count is the scan's.
// (In adaptive mode, also one atomic per segment deferred to a later pass.)
// Adaptive mode's count: one segment an invocation (its rounds differ between
// segments).
@compute @workgroup_size(64)
fn count(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let index = linear_index(gid, groups);
    if index < params.segment_count {
        count_segment(index, FIRST_COUNT);
    }
}

// Exact and pow2 mode's count: four segments an invocation, their counts stored
// as one vector (on lavapipe, 1M cubics: count and scan 14.3 ms against 15.2,
// medians of eight alternations, against one a lane).
@compute @workgroup_size(64)
fn count_quads(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let index = linear_index(gid, groups);
    let first = 4u * index;
    if first >= params.segment_count {
        return;
    }
    // (Straight-line code: no loop whose trip count differs between lanes.)
    let c0 = counted_within(first);
    let c1 = counted_within(first + 1u);
    let c2 = counted_within(first + 2u);
    let c3 = counted_within(first + 3u);
    count_quads_out[index] = vec4<u32>(c0.y, c1.y, c2.y, c3.y);
}

// What `counted` gives segment `index`, its level written; 0s past the chunk
// (their count words, which the scan reads as 0, and no level).
fn counted_within(index: u32) -> vec2<u32> {
    if index >= params.segment_count {
        return vec2<u32>(0u);
    }
    let c = counted(index, FIRST_COUNT);
    levels[index] = c.x;
    return c;
}

// Whether every coordinate of v is finite (from the bits: a shader compiler may
// assume that no float is NaN or infinite).
fn finite3(v: vec3<f32>) -> bool {
    let exponents = bitcast<vec3<u32>>(v) & vec3<u32>(0x7f800000u);
    return all(exponents != vec3<u32>(0x7f800000u));
}

// Whether the written end point v (of the caller's buffers) is the curve's end
// o + q within what this pass budgets for every written vertex: each coordinate
// within (1 − 2^-12)·u·(2|o| + 3|q|) + 2^-122 (src/tessellate/budget.rs
// `misplaced_end` derives it and names what is refused). o + q = c + r exactly
// (the error-free sum: additions rounded to nearest, in this order), so
// v − (o + q) = (v − c) − r, computed within 2u of itself. Every step goes through
// `opaque`, so that a compiler that reassociates (fast math, as Metal's by
// default) cannot fold r away.
fn written_at(v: vec3<f32>, o: vec3<f32>, q: vec3<f32>) -> bool {
    let c = opaque(o + q);
    let b = opaque(c - o);
    let r = opaque(o - opaque(c - b)) + opaque(q - b);
    let off = abs(opaque(v - c) - r);
    let allowed = ((2.0 * U) * abs(o) + (3.0 * U) * abs(q)) * (1.0 - 0x1p-12f) + 0x1p-122f;
    return finite3(c) && all(off <= allowed);
}

// x, as bits the compiler cannot see through: params.bounds is 0 wherever the
// caller's buffers are counted (BOUNDS 0), but only at run time.
fn opaque(x: vec3<f32>) -> vec3<f32> {
    return bitcast<vec3<f32>>(bitcast<vec3<u32>>(x) ^ vec3<u32>(params.bounds));
}

// A refused segment: too fine for f32, or (the caller's buffers) not a segment at
// all. The host reads it back for its error. Its level and count are 0.
fn refuse(index: u32) -> vec2<u32> {
    atomicMin(&status.first_too_fine, index);
    return vec2<u32>(0u);
}

// Counts segment `index`: writes its level and count.
fn count_segment(index: u32, rounds: Rounds) {
    let c = counted(index, rounds);
    levels[index] = c.x;
    if c.y != DEFERRED {
        counts[index] = c.y;
    }
}

// Segment `index`'s level and vertex count, a refusal and a count over max_level
// noted in the status. In adaptive mode, the placement's `rounds`: a segment that
// they leave unsettled goes to the list of a later pass (shaders/adaptive.wgsl),
// its count DEFERRED, to be written by that pass.
fn counted(index: u32, rounds: Rounds) -> vec2<u32> {
    var n = 0u;
    var e = 0;
    var r = 0.0;
    var m2 = 0.0;
    var origin_term = 0.0;
    if BOUNDS == 1u {
        let b = textureLoad(bound_texels, texel_coords(index), 0);
        e = i32(b.x & 0xffffu) - 1024;
        n = b.x >> 16u;
        m2 = bitcast<f32>(b.y);
        r = bitcast<f32>(b.z);
        origin_term = bitcast<f32>(b.w);
    } else {
        let segment = segment_of(index);
        n = segment.info & 0xffu;
        let base = segment.first_point;
        // The caller's buffers (the only ones counted here) are not checked on the
        // host: a degree outside 1 to 7, control points past the buffer's, a
        // coordinate that is not finite or an end point written away from the
        // curve's end (`written_at`) is refused, never tessellated.
        let ends = finite3(segment.origin) && finite3(segment.start) && finite3(segment.end);
        let held = base < params.point_count && n < params.point_count - base;
        if n < 1u || n > 7u || !ends || !held {
            return refuse(index);
        }

        // Scale 2^e: the least power of two at or above the largest relative
        // coordinate, so that the norms below neither overflow nor underflow.
        // R: the largest |q_i|; D: the largest second difference. Cubics (and
        // Hermites), the common case, in straight-line code: the loop's operations
        // (the same bits), without its per-lane trip counts.
        var d = 0.0;
        if is_cubic(n) {
            let p0 = point_of(base);
            let p1 = point_of(base + 1u);
            let p2 = point_of(base + 2u);
            let p3 = point_of(base + 3u);
            let written = written_at(segment.start, segment.origin, p0)
                && written_at(segment.end, segment.origin, p3);
            if !(finite3(p0) && finite3(p1) && finite3(p2) && finite3(p3) && written) {
                return refuse(index);
            }
            let m = max(max(max(largest(p0), largest(p1)), largest(p2)), largest(p3));
            if m > 0.0 {
                e = exponent_of(m);
            }
            let q0 = scale3(p0, -e);
            let q1 = scale3(p1, -e);
            let q2 = scale3(p2, -e);
            let q3 = scale3(p3, -e);
            r = max(max(max(length(q0), length(q1)), length(q2)), length(q3));
            d = max(length(q0 - 2.0 * q1 + q2), length(q1 - 2.0 * q2 + q3));
        } else {
            var m = 0.0;
            var finite = true;
            for (var i = 0u; i <= n; i += 1u) {
                let p = point_of(base + i);
                finite = finite && finite3(p);
                m = max(m, largest(p));
            }
            let written = written_at(segment.start, segment.origin, point_of(base))
                && written_at(segment.end, segment.origin, point_of(base + n));
            if !(finite && written) {
                return refuse(index);
            }
            if m > 0.0 {
                e = exponent_of(m);
            }
            var q1 = vec3<f32>(0.0);
            var q2 = vec3<f32>(0.0);
            for (var i = 0u; i <= n; i += 1u) {
                let q = scale3(point_of(base + i), -e);
                r = max(r, length(q));
                if i >= 2u {
                    d = max(d, length(q2 - 2.0 * q1 + q));
                }
                q2 = q1;
                q1 = q;
            }
        }
        m2 = f32(n * (n - 1u)) * (d * MARGIN + 16.0 * U * r);
        origin_term = 2.0 * norm(segment.origin * U) * MARGIN;
    }
    var a = f32(2u * n + 3u);
    if MODE == 1u {
        a += f32(n);
    }
    let error = scale(a * U * r * MARGIN, e) + origin_term + SLACK;
    if !(params.tolerance > error) {
        return refuse(index);
    }
    // In units of 2^e from here on: every quantity scaled before any arithmetic,
    // so that no rearrangement by the shader compiler can leave the f32 range.
    let tolerance = scale(params.tolerance, -e);
    var ratio = 0.0;
    var tau = 0.0;
    if m2 > 0.0 && tolerance < 0x1p100f {
        tau = (tolerance - scale(error, -e)) * (1.0 - RATIO_MARGIN);
        ratio = (0.125 * m2) / tau * (1.0 + RATIO_MARGIN);
    }

    let level = level_for(ratio);
    var vertices = 0u;
    if MODE == 0u {
        if level <= params.max_level {
            vertices = (1u << level) + 1u;
        }
    } else if MODE == 1u {
        let pieces = exact_pieces(ratio);
        if pieces != 0u && pieces <= (1u << params.max_level) {
            vertices = pieces + 1u;
        }
    } else {
        vertices = adaptive_count(index, n, e, tau, ratio, rounds);
        if vertices == DEFERRED {
            return vec2<u32>(level, DEFERRED);
        }
    }
    if vertices == 0u {
        atomicMin(&status.first_exceeding, index);
    }
    return vec2<u32>(level, vertices);
}


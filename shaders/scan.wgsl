// Scan pass (shaders/ranges.wgsl prepended): exclusive prefix sum of the vertex
// counts, one level of a multi-level scan. `scan_blocks` scans each block of 1024
// values in place and writes the block's sum; the sums are scanned the same way;
// `add_block_offsets` adds each block's scanned sum back. The first level, over
// one value per segment, reads its values from textures instead, four to a
// texel (on lavapipe a storage load is a loop over the lanes, a texel fetch is
// not: src/tessellate/gpu/textures.rs): `scan_counts` scans the counts copied
// into `count_quads` and writes the block-local prefixes to `value_quads` (the
// first level's values, four to a store); `add_block_offsets_quads` adds the
// block sums to those prefixes, copied into `scanned_quads`, and writes the
// offsets to `value_quads`. Within a block each of 64 invocations
// scans 16 consecutive values serially, and one invocation scans the 64 partial
// sums between two barriers: few barriers, which is what a software rasterizer's
// compute (lavapipe runs a workgroup's invocations as loops split at barriers)
// pays for most. The first level also finds the largest value (a segment's
// vertex count) for the count's status: once per block, not per segment (one
// atomic per segment, or a workgroup barrier in the count pass, costs lavapipe
// about a sixth of count and scan together).

struct ScanParams {
    n: u32,
    // 1: atomicMax the level's largest value into scan_status[3] (the first level)
    track_max: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> scan_params: ScanParams;
@group(0) @binding(1) var<storage, read_write> values: array<u32>;
@group(0) @binding(2) var<storage, read_write> block_sums: array<u32>;
// The count's status (shaders/count.wgsl `Status`); word 3 is max_count.
@group(0) @binding(3) var<storage, read_write> scan_status: array<atomic<u32>, 4>;

const BLOCK: u32 = 1024u;
// values per invocation
const PER: u32 = 16u;

// Sums saturate here instead of wrapping: every value is at most SATURATE (counts
// are at most 2^24 + 1, sums are clamped), and a ≥ SATURATE − b is tested before
// adding, so no sum ever wraps (2^31 + 2^31 would). A saturated total tells the
// host the chunk is too large (it is split; any valid total is below). Saturating
// addition is associative, so every offset is min(exact prefix, SATURATE) in
// whatever order it is summed: `scan_mirror` in src/tessellate/gpu/plan.rs.
const SATURATE: u32 = 0x80000000u;

fn add_saturating(a: u32, b: u32) -> u32 {
    let x = min(a, SATURATE);
    let y = min(b, SATURATE);
    if x >= SATURATE - y {
        return SATURATE;
    }
    return x + y;
}

// values[i], 0 past the end.
fn load1(i: u32) -> u32 {
    if i < scan_params.n {
        return values[i];
    }
    return 0u;
}

fn load4(i: u32) -> vec4<u32> {
    return vec4<u32>(load1(i), load1(i + 1u), load1(i + 2u), load1(i + 3u));
}

// `run` plus the four values, in order.
fn sum4(run: u32, v: vec4<u32>) -> u32 {
    return add_saturating(add_saturating(add_saturating(add_saturating(run, v.x), v.y), v.z), v.w);
}

fn max4(v: vec4<u32>) -> u32 {
    return max(max(v.x, v.y), max(v.z, v.w));
}

// Stores the exclusive prefix `acc` of the four values from values[i] (those
// before the end); returns the prefix after them.
fn write4(i: u32, acc: u32, v: vec4<u32>) -> u32 {
    let p = prefixes4(acc, v);
    store1(i, p.x);
    store1(i + 1u, p.y);
    store1(i + 2u, p.z);
    store1(i + 3u, p.w);
    return add_saturating(p.w, v.w);
}

fn store1(i: u32, x: u32) {
    if i < scan_params.n {
        values[i] = x;
    }
}

// The first level's inputs, four values a texel (texel q: values 4q to 4q + 3;
// the last texel's words past n are not the level's).
@group(0) @binding(4) var count_quads: texture_2d<u32>;
// The first level's values (bound in place of `values`), four to a vector: the
// first level's passes store a texel's four at once, not one by one (on lavapipe
// each store is a loop over the lanes; 1M cubics, by timestamps in quiet
// minutes: the scan of the counts 2.9 ms against 3.3, the pass adding the block
// sums 1.2 against 1.6). The buffers hold whole texels
// (src/tessellate/gpu/textures.rs `quad_bytes`).
@group(0) @binding(6) var<storage, read_write> value_quads: array<vec4<u32>>;
@group(0) @binding(5) var scanned_quads: texture_2d<u32>;

// Texel q of `quads`, its words from value n on 0.
fn quad(quads: texture_2d<u32>, q: u32) -> vec4<u32> {
    let v = textureLoad(quads, texel_coords(q), 0);
    let at = vec4<u32>(4u * q) + vec4<u32>(0u, 1u, 2u, 3u);
    return select(v, vec4<u32>(0u), at >= vec4<u32>(scan_params.n));
}

var<workgroup> sums: array<u32, 64>;
var<workgroup> maxima: array<u32, 64>;

@compute @workgroup_size(64)
fn scan_blocks(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let base = wid.x * BLOCK + lid.x * PER;
    // The invocation's PER values, loaded once and kept for the second half (0
    // past the end: they add nothing), in straight-line code (on lavapipe every
    // load is a loop over the lanes; a loop's run-time index would keep an array
    // of them in memory).
    let a = load4(base);
    let b = load4(base + 4u);
    let c = load4(base + 8u);
    let d = load4(base + 12u);
    let prefix = scan_block(lid.x, wid.x, a, b, c, d);
    // Their exclusive prefixes, in place.
    write4(base + 12u, write4(base + 8u, write4(base + 4u, write4(base, prefix, a), b), c), d);
}

// The first level: the same, its values fetched from `count_quads`.
@compute @workgroup_size(64)
fn scan_counts(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let q = (wid.x * BLOCK + lid.x * PER) / 4u;
    let a = quad(count_quads, q);
    let b = quad(count_quads, q + 1u);
    let c = quad(count_quads, q + 2u);
    let d = quad(count_quads, q + 3u);
    let prefix = scan_block(lid.x, wid.x, a, b, c, d);
    // Four stores of four prefixes (the words past the level's last value as
    // well: nothing reads them), in the texels the level holds.
    let texels = (scan_params.n + 3u) / 4u;
    var run = prefix;
    if q < texels {
        value_quads[q] = prefixes4(run, a);
    }
    run = sum4(run, a);
    if q + 1u < texels {
        value_quads[q + 1u] = prefixes4(run, b);
    }
    run = sum4(run, b);
    if q + 2u < texels {
        value_quads[q + 2u] = prefixes4(run, c);
    }
    run = sum4(run, c);
    if q + 3u < texels {
        value_quads[q + 3u] = prefixes4(run, d);
    }
}

// The exclusive prefixes of the four values v after `run`.
fn prefixes4(run: u32, v: vec4<u32>) -> vec4<u32> {
    let x = add_saturating(run, v.x);
    let y = add_saturating(x, v.y);
    return vec4<u32>(run, x, y, add_saturating(y, v.z));
}

// Scans block `block`'s values, invocation `lane` holding its PER values a to d
// (from value block·BLOCK + lane·PER): the block's sum to `block_sums`; returns
// the exclusive prefix of the invocation's first value.
fn scan_block(lane: u32, block: u32, a: vec4<u32>, b: vec4<u32>, c: vec4<u32>, d: vec4<u32>) -> u32 {
    let run = sum4(sum4(sum4(sum4(0u, a), b), c), d);
    let largest = max(max(max4(a), max4(b)), max(max4(c), max4(d)));
    sums[lane] = run;
    maxima[lane] = largest;
    workgroupBarrier();
    if lane == 0u {
        var acc = 0u;
        var m = 0u;
        for (var k = 0u; k < 64u; k += 1u) {
            let t = sums[k];
            sums[k] = acc;
            acc = add_saturating(acc, t);
            m = max(m, maxima[k]);
        }
        if scan_params.track_max != 0u {
            atomicMax(&scan_status[3], m);
        }
    }
    workgroupBarrier();
    let prefix = sums[lane];
    if lane == 63u {
        block_sums[block] = add_saturating(prefix, run);
    }
    return prefix;
}

@compute @workgroup_size(64)
fn add_block_offsets(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let offset = block_sums[wid.x];
    for (var j = 0u; j < PER; j += 1u) {
        let i = wid.x * BLOCK + j * 64u + lid.x;
        if i < scan_params.n {
            values[i] = add_saturating(values[i], offset);
        }
    }
}

// The first level's: the block-local prefixes fetched from `scanned_quads`, four
// a texel, the sums added, the offsets stored to `value_quads` (the words past
// the level's last value as well: nothing reads them).
@compute @workgroup_size(64)
fn add_block_offsets_quads(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let offset = block_sums[wid.x];
    let texels = (scan_params.n + 3u) / 4u;
    for (var j = 0u; j < PER / 4u; j += 1u) {
        let q = wid.x * (BLOCK / 4u) + j * 64u + lid.x;
        if q < texels {
            let v = quad(scanned_quads, q);
            value_quads[q] = vec4<u32>(
                add_saturating(v.x, offset),
                add_saturating(v.y, offset),
                add_saturating(v.z, offset),
                add_saturating(v.w, offset),
            );
        }
    }
}

// Scan pass: exclusive prefix sum of the vertex counts, one level of a
// multi-level scan. `scan_blocks` scans each block of 1024 values in place and
// writes the block's sum; the sums are scanned the same way; `add_block_offsets`
// adds each block's scanned sum back. Within a block each of 64 invocations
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
    var a = acc;
    store1(i, a);
    a = add_saturating(a, v.x);
    store1(i + 1u, a);
    a = add_saturating(a, v.y);
    store1(i + 2u, a);
    a = add_saturating(a, v.z);
    store1(i + 3u, a);
    return add_saturating(a, v.w);
}

fn store1(i: u32, x: u32) {
    if i < scan_params.n {
        values[i] = x;
    }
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
    let run = sum4(sum4(sum4(sum4(0u, a), b), c), d);
    let largest = max(max(max4(a), max4(b)), max(max4(c), max4(d)));
    sums[lid.x] = run;
    maxima[lid.x] = largest;
    workgroupBarrier();
    if lid.x == 0u {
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
    let prefix = sums[lid.x];
    write4(base + 12u, write4(base + 8u, write4(base + 4u, write4(base, prefix, a), b), c), d);
    if lid.x == 63u {
        block_sums[wid.x] = add_saturating(prefix, run);
    }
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

// Scan pass: exclusive prefix sum of the vertex counts, one level of a
// multi-level scan. `scan_blocks` scans each block of 256 values in place and
// writes the block's sum; the sums are scanned the same way; `add_block_offsets`
// adds each block's scanned sum back.

struct ScanParams {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> scan_params: ScanParams;
@group(0) @binding(1) var<storage, read_write> values: array<u32>;
@group(0) @binding(2) var<storage, read_write> block_sums: array<u32>;

const BLOCK: u32 = 256u;

// Sums saturate here instead of wrapping: every value is at most SATURATE (counts
// are at most 2^24 + 1, sums are clamped), and a ≥ SATURATE − b is tested before
// adding, so no sum ever wraps (2^31 + 2^31 would). A saturated total tells the
// host the chunk is too large (it is split; any valid total is below). Mirrored
// in u32 by `scan_mirror` in src/tessellate/gpu/plan.rs.
const SATURATE: u32 = 0x80000000u;

fn add_saturating(a: u32, b: u32) -> u32 {
    let x = min(a, SATURATE);
    let y = min(b, SATURATE);
    if x >= SATURATE - y {
        return SATURATE;
    }
    return x + y;
}

var<workgroup> partial: array<u32, 256>;

@compute @workgroup_size(256)
fn scan_blocks(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let i = wid.x * BLOCK + lid.x;
    var value = 0u;
    if i < scan_params.n {
        value = values[i];
    }
    partial[lid.x] = value;
    workgroupBarrier();
    // Hillis–Steele inclusive scan in workgroup memory.
    for (var offset = 1u; offset < BLOCK; offset <<= 1u) {
        var add = 0u;
        if lid.x >= offset {
            add = partial[lid.x - offset];
        }
        workgroupBarrier();
        partial[lid.x] = add_saturating(partial[lid.x], add);
        workgroupBarrier();
    }
    if i < scan_params.n {
        values[i] = partial[lid.x] - value;
    }
    if lid.x == BLOCK - 1u {
        block_sums[wid.x] = partial[lid.x];
    }
}

@compute @workgroup_size(256)
fn add_block_offsets(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    if gid.x < scan_params.n {
        values[gid.x] = add_saturating(values[gid.x], block_sums[wid.x]);
    }
}

// Each segment's vertex count and first vertex (the scan's offset), as the count
// and scan wrote them, in textures laid out as shaders/input.wgsl's: the counts
// the scan's copy, four to a texel (shaders/scan.wgsl `count_quads`), the
// offsets an R32Uint copy made after the scan (on lavapipe a fetch costs about
// half a storage load: src/tessellate/gpu/textures.rs `SegmentTexels`). Read by
// the emit (shaders/emit.wgsl) and the store-only ceiling (shaders/fill.wgsl).
@group(0) @binding(3) var count_quads: texture_2d<u32>;
@group(0) @binding(5) var offset_texels: texture_2d<u32>;

// Segment i's count: word i mod 4 of texel i / 4.
fn count_of(i: u32) -> u32 {
    return word_of(textureLoad(count_quads, texel_coords(i >> 2u), 0), i & 3u);
}

fn offset_of(i: u32) -> u32 {
    return textureLoad(offset_texels, texel_coords(i), 0).x;
}

// A chunk's input as the count and emit passes read it: the packed buffers
// (shaders/common.wgsl `Segment`, the control points as vec4) copied into
// rgba32uint textures, texel k of one at (k mod 2^ROW_BITS, k / 2^ROW_BITS)
// (src/tessellate/gpu/textures.rs lays them out and copies them). On lavapipe a
// storage-buffer load whose address differs between lanes is a loop over the
// lanes, each lane's word inserted through the stack, about 4 ms per word per 1M
// segments; a texel fetch, all four words, costs about 2 ms (BENCHMARKS.md,
// "Input in textures"). The words are the buffers' bits: bitcast, never
// converted.
//
// Two layouts, the pipeline's `PLANAR` constant says which (src/tessellate/gpu/
// layout.rs `PackPlan`): the wide one (three texels a header, one a point) and,
// for a chunk every z of which is +0, the planar one (two texels a header,
// `GpuPlanarSegment`, and two points a texel, each segment's from an even index):
// a cubic's header and points in four fetches instead of seven. The planar
// layout's z are given as +0, the bits every z of such a chunk has.
override PLANAR: bool = false;

// Segment i: texels 3i to 3i + 2 (origin and first_point, start and info, end);
// planar, texels 2i and 2i + 1 (origin.xy and start.xy; end.xy, first_point and
// info).
@group(0) @binding(1) var segment_texels: texture_2d<u32>;
// Control point i: texel i (x, y, z, unused); planar, half i mod 2 of texel i / 2.
@group(0) @binding(2) var point_texels: texture_2d<u32>;

// (Texel k's coordinates: shaders/ranges.wgsl `texel_coords`.)

// Texel `k` of segment i's header (0 to 2; planar, 0 and 1).
fn segment_texel(i: u32, k: u32) -> vec4<u32> {
    return textureLoad(segment_texels, texel_coords(select(3u, 2u, PLANAR) * i + k), 0);
}

// x and y of `v` (bits), z +0.
fn planar_point(v: vec2<u32>) -> vec3<f32> {
    return vec3<f32>(bitcast<vec2<f32>>(v), 0.0);
}

// Segment i, every word.
fn segment_of(i: u32) -> Segment {
    let a = segment_texel(i, 0u);
    let b = segment_texel(i, 1u);
    if PLANAR {
        return Segment(planar_point(a.xy), b.z, planar_point(a.zw), b.w, planar_point(b.xy), 0u);
    }
    let c = segment_texel(i, 2u);
    return Segment(
        bitcast<vec3<f32>>(a.xyz),
        a.w,
        bitcast<vec3<f32>>(b.xyz),
        b.w,
        bitcast<vec3<f32>>(c.xyz),
        c.w,
    );
}

// Where segment i's control points start (one fetch).
fn first_point_of(i: u32) -> u32 {
    if PLANAR {
        return segment_texel(i, 1u).z;
    }
    return segment_texel(i, 0u).w;
}

// Control point i (relative to its segment's origin).
fn point_of(i: u32) -> vec3<f32> {
    if PLANAR {
        let v = textureLoad(point_texels, texel_coords(i >> 1u), 0);
        return planar_point(select(v.xy, v.zw, (i & 1u) == 1u));
    }
    return bitcast<vec3<f32>>(textureLoad(point_texels, texel_coords(i), 0).xyz);
}

// A cubic's four control points, from point i (a segment's first: even in the
// planar layout, two texels).
struct Points4 {
    p0: vec3<f32>,
    p1: vec3<f32>,
    p2: vec3<f32>,
    p3: vec3<f32>,
}

fn points4_of(i: u32) -> Points4 {
    if PLANAR {
        let a = textureLoad(point_texels, texel_coords(i >> 1u), 0);
        let b = textureLoad(point_texels, texel_coords((i >> 1u) + 1u), 0);
        return Points4(planar_point(a.xy), planar_point(a.zw), planar_point(b.xy), planar_point(b.zw));
    }
    return Points4(point_of(i), point_of(i + 1u), point_of(i + 2u), point_of(i + 3u));
}

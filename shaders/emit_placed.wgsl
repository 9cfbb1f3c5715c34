// Adaptive mode's side of the emit pass (appended to shaders/emit.wgsl for
// adaptive mode's pipelines only): the placed parameters of a segment whose
// placement the count wrote (shaders/placement.wgsl).

// Each segment's placement, its PLACEMENT_WORDS words copied after the count
// from the levels buffer (from params.placement_base) into four texels, laid
// out as shaders/input.wgsl's (src/tessellate/gpu/textures.rs
// `PLACEMENT_TEXELS`): on lavapipe four fetches cost far less than sixteen
// storage loads, and each vertex's listed breakpoint a fetch less than a load.
@group(0) @binding(4) var placement_texels: texture_2d<u32>;

// Texel j (0 to 3) of segment `index`'s placement.
fn placement_texel(index: u32, j: u32) -> vec4<u32> {
    return textureLoad(placement_texels, texel_coords(4u * index + j), 0);
}

// Word w (0 to 15) of segment `index`'s placement.
fn placement_word(index: u32, w: u32) -> u32 {
    return word_of(placement_texel(index, w >> 2u), w & 3u);
}

// Word w (0 to 15) of a placement.
fn word_in(words: Words, w: u32) -> u32 {
    let v = select(select(words.a, words.b, w >= 4u), select(words.c, words.d, w >= 12u), w >= 8u);
    return word_of(v, w & 3u);
}

// Segment `index`'s placement.
fn load_placement(index: u32) -> Words {
    return Words(
        placement_texel(index, 0u),
        placement_texel(index, 1u),
        placement_texel(index, 2u),
        placement_texel(index, 3u),
    );
}

// Whether segment `index` has a placement (adaptive mode, not uniform): the flag
// half of its last word.
fn is_placed(index: u32) -> bool {
    return params.mode == 2u && (placement_texel(index, 3u).w >> 16u) == 0u;
}

// The written parameter of vertex k of `pieces` of placed segment `index`.
fn placed_parameter_of(index: u32, k: u32, pieces: u32) -> u32 {
    if pieces <= LISTED {
        return listed_parameter(index, k, pieces);
    }
    var bin = 0u;
    return placed_parameter(load_placement(index), k, pieces, &bin);
}

// Breakpoint k of `pieces` (at most LISTED) of segment `index`'s placement,
// written as its breakpoints.
fn listed_parameter(index: u32, k: u32, pieces: u32) -> u32 {
    if k >= pieces {
        return 16777216u;
    }
    if k == 0u {
        return 0u;
    }
    return placement_word(index, k - 1u);
}

// The interior vertices of placed segment `index`.
fn emit_placed(segment: Segment, index: u32, first: u32, pieces: u32) {
    if pieces <= LISTED {
        emit_listed(segment, index, first, pieces);
        return;
    }
    let words = load_placement(index);
    var bin = 0u;
    if CUBICS_ONLY {
        // The points in registers and the triangle inline, as `vertex` computes
        // a cubic's (the same bits), without `Curve`'s array and the general
        // degree's triangle, which lavapipe runs masked for every cubic.
        let c = load_cubic(segment);
        for (var k = 1u; k < pieces; k += 1u) {
            let t = f32(placed_parameter(words, k, pieces, &bin)) * GRID;
            store(first + k, cubic_vertex(c, t));
        }
        return;
    }
    let c = load_curve(segment);
    for (var k = 1u; k < pieces; k += 1u) {
        store(first + k, vertex(segment, c, k, pieces, placed_parameter(words, k, pieces, &bin)));
    }
}

// The interior vertices of placed segment `index`, written as its breakpoints.
// A loop of its own, beside emit_placed's: one loop choosing per vertex between
// the loaded breakpoint and the table's made the emit 10 % slower on lavapipe
// (1M cubics at 0.25: 154-160 ms against 139-148, alternated in the same minutes).
// Its four texels fetched once, each breakpoint chosen from them: on lavapipe a
// fetch a vertex took longer (1M cubics at 0.25: the emit's minima 47.6-48.4 ms
// against 43.8-44.1, alternated in the same minutes).
fn emit_listed(segment: Segment, index: u32, first: u32, pieces: u32) {
    if CUBICS_ONLY {
        let c = load_cubic(segment);
        let words = load_placement(index);
        for (var k = 1u; k < pieces; k += 1u) {
            store(first + k, cubic_vertex(c, f32(word_in(words, k - 1u)) * GRID));
        }
        return;
    }
    let c = load_curve(segment);
    let words = load_placement(index);
    for (var k = 1u; k < pieces; k += 1u) {
        store(first + k, vertex(segment, c, k, pieces, word_in(words, k - 1u)));
    }
}
